#include "core/ply.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cstring>
#include <utility>

#include <fmt/format.h>

#include "core/check.h"
#include "core/error.h"

namespace srf {
namespace {

// The PLY 1.0 names of the types, then the sized names later writers use.
constexpr std::pair<const char*, PlyType> kTypeNames[] = {
    {"char", PlyType::kInt8},      {"uchar", PlyType::kUint8},    {"short", PlyType::kInt16},
    {"ushort", PlyType::kUint16},  {"int", PlyType::kInt32},      {"uint", PlyType::kUint32},
    {"float", PlyType::kFloat32},  {"double", PlyType::kFloat64}, {"int8", PlyType::kInt8},
    {"uint8", PlyType::kUint8},    {"int16", PlyType::kInt16},    {"uint16", PlyType::kUint16},
    {"int32", PlyType::kInt32},    {"uint32", PlyType::kUint32},  {"float32", PlyType::kFloat32},
    {"float64", PlyType::kFloat64}};

constexpr char kTypeList[] =
    "char, uchar, short, ushort, int, uint, float, double (or int8 .. float64)";

bool TypeOf(std::string_view name, PlyType* type) {
  for (const auto& [n, t] : kTypeNames)
    if (name == n) {
      *type = t;
      return true;
    }
  return false;
}

bool IsInteger(PlyType t) { return t != PlyType::kFloat32 && t != PlyType::kFloat64; }

// A header word as shown in a message: at most 40 characters.
std::string Shown(std::string_view word) {
  return std::string(word.substr(0, 40)) + (word.size() > 40 ? "..." : "");
}

std::vector<std::string_view> Words(std::string_view line) {
  std::vector<std::string_view> words;
  size_t i = 0;
  auto space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; };
  while (i < line.size()) {
    while (i < line.size() && space(line[i])) ++i;
    const size_t b = i;
    while (i < line.size() && !space(line[i])) ++i;
    if (i > b) words.push_back(line.substr(b, i - b));
  }
  return words;
}

// One header line's property, or an InputError naming it.
PlyProperty ParseProperty(const std::vector<std::string_view>& w, const std::string& file,
                          int line) {
  PlyProperty p;
  p.line = line;
  p.is_list = w.size() > 1 && w[1] == "list";
  if (w.size() != (p.is_list ? 5u : 3u))
    throw InputError(file, "property",
                     p.is_list ? "expected \"property list <count type> <item type> <name>\""
                               : "expected \"property <type> <name>\"",
                     line);
  p.name = std::string(w.back());
  const std::string field = "property " + Shown(p.name);
  const std::string_view type = p.is_list ? w[3] : w[1];
  if (!TypeOf(type, &p.type))
    throw InputError(file, field,
                     fmt::format("expected a type {}, got \"{}\"", kTypeList, Shown(type)), line);
  if (p.is_list && (!TypeOf(w[2], &p.count_type) || !IsInteger(p.count_type)))
    throw InputError(
        file, field,
        fmt::format("expected an integer type for the list's count, got \"{}\"", Shown(w[2])),
        line);
  return p;
}

// Bytes a record of `e` takes at the least: its scalars and list counts in binary, one character
// per property in ASCII, and never less than one (so a count of empty records is bounded too).
uint64_t MinRecordBytes(const PlyElement& e, PlyFormat format) {
  uint64_t bytes = 0;
  for (const PlyProperty& p : e.properties)
    bytes += format == PlyFormat::kAscii ? 1 : PlyTypeSize(p.is_list ? p.count_type : p.type);
  return std::max<uint64_t>(bytes, 1);
}

}  // namespace

size_t PlyTypeSize(PlyType type) {
  switch (type) {
    case PlyType::kInt8:
    case PlyType::kUint8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 0;
}

const char* PlyTypeName(PlyType type) {
  for (const auto& [n, t] : kTypeNames)
    if (t == type) return n;
  return "?";
}

int PlyElement::Find(std::string_view property) const {
  for (size_t i = 0; i < properties.size(); ++i)
    if (properties[i].name == property) return int(i);
  return -1;
}

size_t PlyElement::FixedRecordBytes() const {
  size_t bytes = 0;
  for (const PlyProperty& p : properties) {
    if (p.is_list) return 0;
    bytes += PlyTypeSize(p.type);
  }
  return bytes;
}

const PlyElement* PlyHeader::Find(std::string_view element) const {
  for (const PlyElement& e : elements)
    if (e.name == element) return &e;
  return nullptr;
}

PlyHeader ParsePlyHeader(std::string_view data, const std::string& file) {
  const auto not_ply = [&] {
    return InputError(file, "header", R"(expected a PLY file ("ply" ... "end_header"))");
  };
  // Only the first kMaxPlyHeaderBytes are searched for the header's lines.
  const std::string_view head = data.substr(0, std::min(data.size(), kMaxPlyHeaderBytes));
  PlyHeader h;
  bool seen_format = false, ended = false;
  size_t pos = 0;
  for (int line = 1; !ended; ++line) {
    const size_t nl = head.find('\n', pos);
    if (nl == std::string_view::npos) throw not_ply();  // every header line ends in a newline
    std::string_view text = head.substr(pos, nl - pos);
    pos = nl + 1;
    if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
    if (line == 1) {
      if (text != "ply") throw not_ply();
      continue;
    }
    const std::vector<std::string_view> w = Words(text);
    if (w.empty() || w[0] == "obj_info") continue;
    if (w[0] == "end_header") {
      if (w.size() != 1) throw InputError(file, "end_header", "expected nothing after it", line);
      ended = true;
    } else if (w[0] == "comment") {
      const size_t at = text.find("comment") + 7;
      const size_t start = std::min(text.size(), text.find_first_not_of(" \t", at));
      h.comments.emplace_back(text.substr(start));
    } else if (w[0] == "format") {
      if (seen_format) throw InputError(file, "format", "expected one format line", line);
      const std::string_view name = w.size() > 1 ? w[1] : "";
      if (w.size() != 3 || w[2] != "1.0" ||
          (name != "ascii" && name != "binary_little_endian" && name != "binary_big_endian"))
        throw InputError(file, "format",
                         "expected ascii, binary_little_endian or binary_big_endian, version 1.0",
                         line);
      h.format = name == "ascii"                  ? PlyFormat::kAscii
                 : name == "binary_little_endian" ? PlyFormat::kBinaryLittleEndian
                                                  : PlyFormat::kBinaryBigEndian;
      h.format_line = line;
      seen_format = true;
    } else if (w[0] == "element") {
      if (w.size() != 3)
        throw InputError(file, "element", "expected \"element <name> <count>\"", line);
      PlyElement e;
      e.name = std::string(w[1]);
      e.line = line;
      const std::string field = "element " + Shown(e.name);
      if (h.Find(e.name)) throw InputError(file, field, "expected each element once", line);
      const std::string_view n = w[2];
      const auto [end, ec] = std::from_chars(n.data(), n.data() + n.size(), e.count);
      if (ec != std::errc() || end != n.data() + n.size())
        throw InputError(
            file, field,
            fmt::format("expected a record count (an integer from 0), got \"{}\"", Shown(n)), line);
      h.elements.push_back(std::move(e));
    } else if (w[0] == "property") {
      if (h.elements.empty())
        throw InputError(file, "property", "expected an element before its properties", line);
      PlyProperty p = ParseProperty(w, file, line);
      PlyElement& e = h.elements.back();
      if (e.Find(p.name) >= 0)
        throw InputError(file, "property " + Shown(p.name), "expected each property once", line);
      e.properties.push_back(std::move(p));
    } else {
      throw InputError(file, "header", fmt::format("unexpected \"{}\"", Shown(w[0])), line);
    }
  }
  if (!seen_format) throw InputError(file, "format", "expected a format line before end_header");
  h.body = pos;
  // Every element's records fit in what follows the header, counted without overflow.
  uint64_t left = data.size() - h.body;
  for (const PlyElement& e : h.elements) {
    const uint64_t min_record = MinRecordBytes(e, h.format);
    if (e.count > left / min_record)
      throw InputError(file, "element " + Shown(e.name),
                       fmt::format("expected {} records of at least {} bytes, found {} bytes after "
                                   "the header (element counts beyond the file, or a truncated "
                                   "file)",
                                   e.count, min_record, left),
                       e.line);
    left -= e.count * min_record;
  }
  return h;
}

PlyBinaryReader::PlyBinaryReader(std::string_view data, const PlyHeader& header, std::string file)
    : p_(reinterpret_cast<const unsigned char*>(data.data()) + header.body),
      end_(reinterpret_cast<const unsigned char*>(data.data()) + data.size()),
      swap_((header.format == PlyFormat::kBinaryBigEndian) !=
            (std::endian::native == std::endian::big)),
      file_(std::move(file)) {
  CHECK(header.format != PlyFormat::kAscii && header.body <= data.size());
}

double PlyBinaryReader::Read(PlyType type, const std::string& element) {
  const size_t n = PlyTypeSize(type);
  if (Remaining() < n) throw InputError(file_, element, "binary data ends early (truncated file)");
  unsigned char b[8];
  std::memcpy(b, p_, n);
  p_ += n;
  if (swap_) std::reverse(b, b + n);
  auto as = [&b](auto v) {
    std::memcpy(&v, b, sizeof(v));
    return double(v);
  };
  switch (type) {
    case PlyType::kInt8:
      return as(int8_t());
    case PlyType::kUint8:
      return as(uint8_t());
    case PlyType::kInt16:
      return as(int16_t());
    case PlyType::kUint16:
      return as(uint16_t());
    case PlyType::kInt32:
      return as(int32_t());
    case PlyType::kUint32:
      return as(uint32_t());
    case PlyType::kFloat32:
      return as(float());
    case PlyType::kFloat64:
      return as(double());
  }
  return 0;
}

}  // namespace srf
