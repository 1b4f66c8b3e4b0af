#include "core/ply.h"

#include <cstring>
#include <functional>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"

namespace srf {
namespace {

const char kHeader[] =
    "ply\r\n"
    "format binary_big_endian 1.0\n"
    "comment made by hand\n"
    "obj_info ignored\n"
    "element vertex 2\n"
    "property float32 x\n"
    "property uchar red\n"
    "\n"
    "element face 1\n"
    "property list uint8 int vertex_indices\n"
    "end_header\n";

// The InputError of parsing `data`, or a failure when it parses.
InputError Rejection(const std::string& data) {
  try {
    ParsePlyHeader(data, "t.ply");
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted:\n" << data;
  return InputError("", "", "");
}

TEST(Ply, ParsesElementsPropertiesCommentsAndTheBodyOffset) {
  const std::string body(2 * 5 + 1 + 3 * 4, '\0');
  const std::string data = kHeader + body;
  const PlyHeader h = ParsePlyHeader(data, "t.ply");
  EXPECT_EQ(h.format, PlyFormat::kBinaryBigEndian);
  EXPECT_EQ(h.format_line, 2);
  ASSERT_EQ(h.comments.size(), 1u);
  EXPECT_EQ(h.comments[0], "made by hand");
  EXPECT_EQ(h.body, std::strlen(kHeader));
  ASSERT_EQ(h.elements.size(), 2u);
  const PlyElement* v = h.Find("vertex");
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(v->count, 2u);
  EXPECT_EQ(v->line, 5);
  ASSERT_EQ(v->properties.size(), 2u);
  EXPECT_EQ(v->properties[0].type, PlyType::kFloat32);
  EXPECT_EQ(v->properties[1].type, PlyType::kUint8);
  EXPECT_EQ(v->Find("red"), 1);
  EXPECT_EQ(v->Find("green"), -1);
  EXPECT_EQ(v->FixedRecordBytes(), 5u);
  const PlyElement* f = h.Find("face");
  ASSERT_NE(f, nullptr);
  EXPECT_TRUE(f->properties[0].is_list);
  EXPECT_EQ(f->properties[0].count_type, PlyType::kUint8);
  EXPECT_EQ(f->properties[0].type, PlyType::kInt32);
  EXPECT_EQ(f->FixedRecordBytes(), 0u);
  EXPECT_EQ(h.Find("edge"), nullptr);
  EXPECT_STREQ(PlyTypeName(PlyType::kFloat32), "float");
  EXPECT_STREQ(PlyTypeName(PlyType::kUint8), "uchar");
  EXPECT_EQ(PlyTypeSize(PlyType::kFloat64), 8u);

  // Values in the file's byte order, and the end of the data is an error, not a read past it.
  std::string be = kHeader;
  for (const char c : {'\x3f', '\x80', '\0', '\0', '\x07'}) be += c;
  PlyBinaryReader r(be, ParsePlyHeader(be + std::string(18, '\0'), "t.ply"), "t.ply");
  EXPECT_EQ(r.Read(PlyType::kFloat32, "vertex"), 1.0);
  EXPECT_EQ(r.Read(PlyType::kUint8, "vertex"), 7.0);
  EXPECT_EQ(r.Remaining(), 0u);
  try {
    r.Read(PlyType::kInt16, "vertex");
    ADD_FAILURE() << "read past the end";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
    EXPECT_EQ(e.field(), "vertex");
  }
}

TEST(Ply, RejectsMalformedHeadersNamingTheFieldAndLine) {
  const std::string ascii = "ply\nformat ascii 1.0\n";
  struct Case {
    std::string data, field;
    int line;
  };
  const Case cases[] = {
      {"solid stl\n", "header", 0},
      {"ply\nformat ascii 1.0\nelement vertex 0\n", "header", 0},  // no end_header
      {"ply\nformat ascii 1.0\nend_header", "header", 0},          // nor its newline
      {"ply\nend_header\n", "format", 0},
      {"ply\nformat ascii 2.0\nend_header\n", "format", 2},
      {"ply\nformat binary 1.0\nend_header\n", "format", 2},
      {ascii + "format ascii 1.0\nend_header\n", "format", 3},
      {ascii + "element vertex -1\nend_header\n", "element vertex", 3},
      {ascii + "element vertex 1e3\nend_header\n", "element vertex", 3},
      {ascii + "element vertex 99999999999999999999999\nend_header\n", "element vertex", 3},
      {ascii + "element vertex\nend_header\n", "element", 3},
      {ascii + "element v 0\nelement v 0\nend_header\n", "element v", 4},
      {ascii + "property float x\nend_header\n", "property", 3},
      {ascii + "element v 0\nproperty half x\nend_header\n", "property x", 4},
      {ascii + "element v 0\nproperty float\nend_header\n", "property", 4},
      {ascii + "element v 0\nproperty list float int i\nend_header\n", "property i", 4},
      {ascii + "element v 0\nproperty list uchar int\nend_header\n", "property", 4},
      {ascii + "element v 0\nproperty float x\nproperty int x\nend_header\n", "property x", 5},
      {ascii + "elephant v 0\nend_header\n", "header", 3},
      {ascii + "end_header now\n", "end_header", 3},
  };
  for (const Case& c : cases) {
    const InputError e = Rejection(c.data);
    EXPECT_EQ(e.file(), "t.ply") << c.data;
    EXPECT_EQ(e.field(), c.field) << c.data << e.what();
    EXPECT_EQ(e.line(), c.line) << c.data << e.what();
  }
  // A header that does not end within its limit is not read to the end of the file.
  const std::string long_header = ascii + std::string(kMaxPlyHeaderBytes, 'c') + "\nend_header\n";
  EXPECT_EQ(Rejection(long_header).field(), "header");
}

TEST(Ply, CountsMustFitTheBytesAfterTheHeader) {
  // Binary: every record takes its scalars and list counts; each element after the ones before.
  const std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty double x\n"
      "element face 3\nproperty list uchar int i\nend_header\n";
  EXPECT_NO_THROW(ParsePlyHeader(header + std::string(2 * 8 + 3, '\0'), "t.ply"));
  const InputError e = Rejection(header + std::string(2 * 8 + 2, '\0'));
  EXPECT_EQ(e.field(), "element face");
  EXPECT_EQ(e.line(), 5);
  EXPECT_NE(std::string(e.what()).find("records"), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("element counts"), std::string::npos) << e.what();
  // Counts whose product with the record size overflows, and records with no property.
  EXPECT_EQ(Rejection("ply\nformat binary_little_endian 1.0\nelement v 18446744073709551615\n"
                      "property double x\nend_header\n")
                .field(),
            "element v");
  EXPECT_EQ(Rejection("ply\nformat ascii 1.0\nelement v 1000\nend_header\n0 0\n").field(),
            "element v");
  // ASCII: at least a character per value.
  EXPECT_NO_THROW(ParsePlyHeader(
      "ply\nformat ascii 1.0\nelement v 2\nproperty int a\nproperty int b\nend_header\n1 2 3 4",
      "t.ply"));
  EXPECT_EQ(Rejection("ply\nformat ascii 1.0\nelement v 4\nproperty int a\nproperty int b\n"
                      "end_header\n1 2 3 4")
                .field(),
            "element v");
}

TEST(Ply, EveryPrefixAndByteFlipParsesOrIsRejected) {
  // For `make asan`: no header may crash or read out of bounds.
  const std::string good = kHeader + std::string(2 * 5 + 1 + 3 * 4, '\x01');
  int parsed = 0, rejected = 0;
  auto run = [&](const std::string& d) {
    try {
      const PlyHeader h = ParsePlyHeader(d, "f");
      EXPECT_LE(h.body, d.size());
      ++parsed;
    } catch (const InputError&) {
      ++rejected;
    }
  };
  for (size_t n = 0; n < good.size(); ++n) run(good.substr(0, n));
  for (size_t i = 0; i < good.size(); ++i)
    for (const int b : {0, 0x7f, 0xff, int('9'), int('-'), int(' '), int('\n'), int('\r')}) {
      std::string g = good;
      g[i] = char(b);
      run(g);
    }
  EXPECT_GT(rejected, 200);
  EXPECT_GT(parsed, 100);
}

}  // namespace
}  // namespace srf
