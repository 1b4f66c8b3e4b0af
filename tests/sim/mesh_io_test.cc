#include "sim/mesh_io.h"

#include <cstring>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"

namespace srf::sim {
namespace {

const char kOff[] =
    "OFF\n# a tetrahedron\n4 4 6\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n"
    "3 0 2 1\n3 0 1 3\n3 0 3 2\n4 1 2 3 1\n";

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

TEST(MeshIo, ReadsOffObjAndPly) {
  const TriangleMesh off = ParseOff(kOff, "t.off");
  EXPECT_EQ(off.NumVertices(), 4u);
  EXPECT_EQ(off.NumTriangles(), 5u);  // the quad becomes a fan of two
  EXPECT_FLOAT_EQ(off.positions[9 + 2], 1.f);

  const TriangleMesh obj = ParseObj(
      "# x\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 1\nf 1/1/1 2//1 3\nf -3 -1 -2\n", "t.obj");
  EXPECT_EQ(obj.NumVertices(), 4u);
  ASSERT_EQ(obj.NumTriangles(), 2u);
  EXPECT_EQ(obj.indices[3], 1u);
  EXPECT_EQ(obj.indices[4], 3u);

  const TriangleMesh ply = ParsePly(
      "ply\nformat ascii 1.0\ncomment c\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nproperty uchar red\nelement face 1\nproperty list uchar int "
      "vertex_indices\nend_header\n0 0 0 9\n1 0 0 9\n0 2 0 9\n3 0 1 2\n",
      "t.ply");
  EXPECT_EQ(ply.NumTriangles(), 1u);
  EXPECT_FLOAT_EQ(ply.positions[7], 2.f);
}

std::string BinaryPly(bool big_endian, int face_count_override = -1, size_t cut = 0) {
  std::string h = std::string("ply\nformat ") +
                  (big_endian ? "binary_big_endian" : "binary_little_endian") +
                  " 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty "
                  "double z\nelement face " +
                  std::to_string(face_count_override < 0 ? 1 : face_count_override) +
                  "\nproperty list uchar uint vertex_indices\nend_header\n";
  auto put = [&](const void* p, size_t n) {
    std::string b(static_cast<const char*>(p), n);
    if (big_endian) std::reverse(b.begin(), b.end());
    h += b;
  };
  for (double v : {0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.5}) put(&v, 8);
  const unsigned char n = 3;
  h += char(n);
  for (uint32_t i : {0u, 1u, 2u}) put(&i, 4);
  if (cut) h.resize(h.size() - cut);
  return h;
}

TEST(MeshIo, ReadsBinaryPlyBothByteOrders) {
  for (bool big : {false, true}) {
    const TriangleMesh m = ParsePly(BinaryPly(big), "b.ply");
    ASSERT_EQ(m.NumTriangles(), 1u);
    EXPECT_FLOAT_EQ(m.positions[8], 0.5f);
    EXPECT_EQ(m.indices[2], 2u);
  }
}

TEST(MeshIo, RejectsTruncatedAndHostileFiles) {
  // Truncated in the middle of the vertex list, the face list, the binary body.
  EXPECT_NE(ErrorOf([] { ParseOff(std::string(kOff).substr(0, 30), "t.off"); }), "no error");
  EXPECT_NE(ErrorOf([] { ParseOff(std::string(kOff).substr(0, sizeof(kOff) - 8), "t.off"); }),
            "no error");
  for (size_t cut : {1, 4, 13, 40})
    EXPECT_NE(ErrorOf([&] { ParsePly(BinaryPly(false, -1, cut), "b.ply"); }).find("truncated"),
              std::string::npos)
        << cut;
  // Counts far beyond the file's size are refused before anything is allocated.
  EXPECT_NE(ErrorOf([] { ParseOff("OFF\n4000000000 1 0\n0 0 0\n", "t.off"); }).find("limit"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseOff("OFF\n1000000 1 0\n0 0 0\n", "t.off"); }).find("does not fit"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParsePly(BinaryPly(false, 50000000), "b.ply"); }), "no error");
  EXPECT_NE(ErrorOf([] { ParseOff("OFF\n-3 1 0\n", "t.off"); }).find("negative"),
            std::string::npos);
  // Indices out of range, in every format.
  EXPECT_NE(ErrorOf([] {
              ParseOff("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "t.off");
            }).find("outside"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseObj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "t.obj"); }), "no error");
  EXPECT_NE(ErrorOf([] { ParseObj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n", "t.obj"); }),
            "no error");
  EXPECT_NE(ErrorOf([] { ParseObj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "t.obj"); }), "no error");
  // A polygon with a huge vertex count, non-finite numbers, garbage, a face of two vertices.
  EXPECT_NE(ErrorOf([] { ParseOff("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n99999999 0 1 2\n", "t.off"); }),
            "no error");
  EXPECT_NE(ErrorOf([] {
              ParseOff("OFF\n3 1 0\nnan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "t.off");
            }).find("finite"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseObj("v 0 0 1e999\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "t.obj"); }),
            "no error");
  EXPECT_NE(ErrorOf([] { ParseObj("v 0 0 x\n", "t.obj"); }).find("t.obj:1:"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseObj("v 0 0 0\nv 1 0 0\nf 1 2\n", "t.obj"); }), "no error");
  EXPECT_NE(ErrorOf([] { ParsePly("ply\nformat ascii 1.0\nend_header\n", "t.ply"); }), "no error");
  EXPECT_NE(ErrorOf([] {
              ParsePly("ply\nformat binary_little_endian 1.0\nelement vertex 1\n", "t.ply");
            }),
            "no error");
  EXPECT_NE(ErrorOf([] { ParsePly("garbage", "t.ply"); }), "no error");
  // An empty mesh is an error, not an empty scene.
  EXPECT_NE(ErrorOf([] { ParseOff("OFF\n0 0 0\n", "t.off"); }).find("no faces"), std::string::npos);
  // Line numbers in text formats.
  const std::string e =
      ErrorOf([] { ParseOff("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "t.off"); });
  EXPECT_NE(e.find(":6"), std::string::npos) << e;
}

TEST(MeshIo, EveryPrefixAndByteFlipParsesOrIsRejected) {
  // A sweep for `make asan`: no input may crash or read out of bounds; each either parses to a
  // mesh whose indices are all valid or throws InputError.
  const std::string files[] = {BinaryPly(false), BinaryPly(true), kOff,
                               "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf -1 -2 -3\n"};
  int parsed = 0, rejected = 0;
  for (int k = 0; k < 4; ++k) {
    auto run = [&](const std::string& d) {
      try {
        const TriangleMesh m = k < 2    ? ParsePly(d, "f")
                               : k == 2 ? ParseOff(d, "f")
                                        : ParseObj(d, "f");
        for (uint32_t i : m.indices) ASSERT_LT(i, m.NumVertices());
        ++parsed;
      } catch (const InputError&) {
        ++rejected;
      }
    };
    const std::string& f = files[k];
    for (size_t n = 0; n < f.size(); ++n) run(f.substr(0, n));
    for (size_t i = 0; i < f.size(); ++i)
      for (int b : {0, 0x7f, 0xff, int('9'), int('-'), int(' '), int('\n')}) {
        std::string g = f;
        g[i] = char(b);
        run(g);
      }
  }
  EXPECT_GT(rejected, 1000);
  EXPECT_GT(parsed, 100);
}

TEST(MeshIo, LoadsTheDebianBunny) {
  const fs::path bunny = "/usr/share/doc/opencv-doc/examples/viz/data/bunny.ply";
  if (!fs::exists(bunny)) GTEST_SKIP() << "opencv-doc is not installed (scripts/install-deps)";
  const TriangleMesh m = LoadMesh(bunny);
  EXPECT_EQ(m.NumVertices(), 1889u);
  EXPECT_EQ(m.NumTriangles(), 3851u);
  EXPECT_NE(ErrorOf([] { LoadMesh("/nonexistent/x.off"); }), "no error");
  EXPECT_NE(ErrorOf([] { LoadMesh("/etc/hostname.stl"); }), "no error");
}

}  // namespace
}  // namespace srf::sim
