#pragma once
// PLY, the polygon file format of the Stanford scanning repository: a text header naming the
// elements and their properties, then every element's records in order, as ASCII or binary in
// either byte order:
//
//   ply
//   format binary_little_endian 1.0        (or ascii, binary_big_endian; version 1.0)
//   comment any text
//   element vertex 8                       (name, record count)
//   property float x                       (scalar: type, name)
//   element face 12
//   property list uchar int vertex_indices (list: count type, item type, name)
//   end_header
//
// The one parser of PLY headers in srfkit: the surfels (scan/surfels_ply.h), the hull's mesh
// (build/mesh_ply.h) and the simulator's scene meshes (sim/mesh_io.h) read theirs through it and
// check only what their own layout asks for. Files come from outside, so every line and count is
// checked before a reader allocates: each element's records must fit in the bytes after the
// header (a record takes at least its scalars and list counts in binary, one byte per property
// in ASCII), so no count read from a file sizes an allocation beyond the file. Anything else is
// one InputError naming the file, the field (the header line's key: "format", "element vertex",
// "property x") with its line, and what was expected.
//
//   const PlyHeader h = ParsePlyHeader(data, file);
//   const PlyElement* v = h.Find("vertex");
//   PlyBinaryReader r(data, h, file);       // binary bodies: bounds-checked values
//   const double x = r.Read(v->properties[0].type, "vertex");

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace srf {

enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };
enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

// Bytes of one value, and the type's name as the PLY 1.0 header spells it ("uchar", "float").
size_t PlyTypeSize(PlyType type);
const char* PlyTypeName(PlyType type);

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // a scalar's type, or a list's item type
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;  // a list's count (an integer type)
  int line = 0;                          // header line, for errors
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> properties;
  int line = 0;
  // The property's index, or -1.
  int Find(std::string_view property) const;
  // Bytes of a record in a binary body when no property is a list, else 0.
  size_t FixedRecordBytes() const;
};

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  int format_line = 0;
  std::vector<std::string> comments;  // each comment's text after "comment "
  std::vector<PlyElement> elements;   // in file order, names unique
  size_t body = 0;                    // offset of the first byte after the end_header line
  const PlyElement* Find(std::string_view element) const;
};

// Headers longer than this are refused (a file without end_header is not read to its end).
inline constexpr size_t kMaxPlyHeaderBytes = size_t(1) << 20;

// Parses and checks the header at the start of `data`; `file` names the data in errors.
PlyHeader ParsePlyHeader(std::string_view data, const std::string& file);

// A binary body's values in the file's byte order, each read checked against the end of the
// data: past it is an InputError (file, the element, "binary data ends early (truncated file)").
class PlyBinaryReader {
 public:
  PlyBinaryReader(std::string_view data, const PlyHeader& header, std::string file);
  // The next value of `type`, as a double (exact for every PLY type); `element` names the
  // element being read in errors.
  double Read(PlyType type, const std::string& element);
  size_t Remaining() const { return size_t(end_ - p_); }

 private:
  const unsigned char* p_;
  const unsigned char* end_;
  bool swap_;
  std::string file_;
};

}  // namespace srf
