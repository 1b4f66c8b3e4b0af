#include "core/fs.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <vector>

#include <fmt/format.h>
#include <openssl/err.h>
#include <openssl/evp.h>

#include "core/error.h"

namespace srf {
namespace {

std::atomic<uint64_t> g_temp_counter{0};

void FsyncPath(const fs::path& p, bool directory) {
  const int fd = ::open(p.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
  if (fd < 0)
    throw RuntimeError(
        fmt::format("{}: cannot open to sync: {}", p.string(), std::strerror(errno)));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0)
    throw RuntimeError(fmt::format("{}: fsync failed: {}", p.string(), std::strerror(err)));
}

}  // namespace

AtomicOutput::AtomicOutput(fs::path final_path) : final_path_(std::move(final_path)) {
  const fs::path parent = final_path_.parent_path();
  if (!parent.empty()) {
    std::error_code ec;
    fs::create_directories(parent, ec);
    if (ec)
      throw RuntimeError(
          fmt::format("{}: cannot create folder: {}", parent.string(), ec.message()));
  }
  // Name: <final>.tmp.<pid>.<n>, ignored by .gitignore and by every reader of the scan folder.
  temp_path_ = final_path_;
  temp_path_ += fmt::format(".tmp.{}.{}", ::getpid(), g_temp_counter++);
}

AtomicOutput::~AtomicOutput() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_path_, ec);
  }
}

void AtomicOutput::Commit() {
  try {
    FsyncPath(temp_path_, false);
    std::error_code ec;
    fs::rename(temp_path_, final_path_, ec);
    if (ec)
      throw RuntimeError(
          fmt::format("{}: cannot rename into place: {}", final_path_.string(), ec.message()));
    committed_ = true;
    const fs::path parent = final_path_.parent_path();
    FsyncPath(parent.empty() ? fs::path(".") : parent, true);
  } catch (...) {
    if (!committed_) {
      std::error_code ec;
      fs::remove(temp_path_, ec);
    }
    throw;
  }
}

void RequireParentFolder(const fs::path& output, const std::string& flag) {
  const fs::path parent = fs::absolute(output).parent_path();
  std::error_code ec;
  if (!fs::is_directory(parent, ec))
    throw InputError("<flags>", flag,
                     fmt::format("no such folder {} for {} (create it first)",
                                 output.parent_path().string(), output.string()));
}

void WriteStreamAtomic(const fs::path& path, const std::function<void(std::ostream&)>& write) {
  AtomicOutput out(path);
  {
    std::vector<char> buffer(size_t(1) << 20);
    std::ofstream file;
    file.rdbuf()->pubsetbuf(buffer.data(), std::streamsize(buffer.size()));
    file.open(out.temp_path(), std::ios::binary | std::ios::trunc);
    if (!file)
      throw RuntimeError(fmt::format("{}: cannot create: {}", path.string(), std::strerror(errno)));
    write(file);
    file.flush();
    if (!file)
      throw RuntimeError(fmt::format("{}: write failed: {}", path.string(), std::strerror(errno)));
    file.close();
    if (file.fail())
      throw RuntimeError(fmt::format("{}: close failed: {}", path.string(), std::strerror(errno)));
  }
  out.Commit();
}

void WriteFileAtomic(const fs::path& path, std::string_view bytes) {
  WriteStreamAtomic(path,
                    [&](std::ostream& o) { o.write(bytes.data(), std::streamsize(bytes.size())); });
}

void RequireFile(const fs::path& path, const std::string& what) {
  std::error_code ec;
  const fs::file_status s = fs::status(path, ec);
  if (!fs::exists(s))
    throw InputError(path.string(), "", fmt::format("no such file (expected {})", what));
  if (fs::is_directory(s))
    throw InputError(path.string(), "", fmt::format("a folder, not a file (expected {})", what));
}

void RequireFolder(const fs::path& path, const std::string& what) {
  std::error_code ec;
  const fs::file_status s = fs::status(path, ec);
  if (!fs::exists(s))
    throw InputError(path.string(), "", fmt::format("no such folder (expected {})", what));
  if (!fs::is_directory(s))
    throw InputError(path.string(), "", fmt::format("a file, not a folder (expected {})", what));
}

std::string ReadFile(const fs::path& path) {
  if (!fs::exists(path)) throw InputError(path.string(), "", "no such file");
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw InputError(path.string(), "", "cannot open the file (does it exist, is it readable?)");
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path.string(), "", "read error");
  return data;
}

// ---- SHA-256 through OpenSSL's EVP interface ----
namespace {
[[noreturn]] void ThrowOpenSsl(const char* call) {
  char msg[256] = "unknown error";
  if (const unsigned long e = ERR_get_error(); e != 0) ERR_error_string_n(e, msg, sizeof msg);
  throw RuntimeError(fmt::format("SHA-256: OpenSSL's {} failed: {}", call, msg));
}
}  // namespace

void Sha256::CtxDeleter::operator()(evp_md_ctx_st* ctx) const { EVP_MD_CTX_free(ctx); }

Sha256::Sha256() : ctx_(EVP_MD_CTX_new()) {
  if (!ctx_) ThrowOpenSsl("EVP_MD_CTX_new");
  if (EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr) != 1) ThrowOpenSsl("EVP_DigestInit_ex");
}

void Sha256::Update(const void* data, size_t size) {
  if (size > 0 && EVP_DigestUpdate(ctx_.get(), data, size) != 1) ThrowOpenSsl("EVP_DigestUpdate");
}

Sha256Digest Sha256::Final() {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (EVP_DigestFinal_ex(ctx_.get(), md, &len) != 1 || len != 32)
    ThrowOpenSsl("EVP_DigestFinal_ex");
  Sha256Digest d;
  std::memcpy(d.bytes.data(), md, 32);
  return d;
}

std::string Sha256Digest::Hex() const {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex(64, '0');
  for (size_t i = 0; i < 32; ++i) {
    hex[2 * i] = kHex[bytes[i] >> 4];
    hex[2 * i + 1] = kHex[bytes[i] & 0xf];
  }
  return hex;
}

bool Sha256Digest::FromHex(std::string_view hex, Sha256Digest* out) {
  if (hex.size() != 64) return false;
  const auto value = [](char c) {
    return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
  };
  Sha256Digest d;
  for (size_t i = 0; i < 32; ++i) {
    const int hi = value(hex[2 * i]), lo = value(hex[2 * i + 1]);
    if (hi < 0 || lo < 0) return false;
    d.bytes[i] = uint8_t(hi * 16 + lo);
  }
  *out = d;
  return true;
}

std::string Sha256Hex(std::string_view bytes) {
  Sha256 s;
  s.Update(bytes.data(), bytes.size());
  return s.FinalHex();
}

Sha256Digest Sha256FileDigest(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "", "cannot open the file to compute its digest");
  Sha256 s;
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    s.Update(buf.data(), static_cast<size_t>(in.gcount()));
  }
  if (in.bad()) throw InputError(path.string(), "", "read error while computing its digest");
  return s.Final();
}

std::string Sha256File(const fs::path& path) { return Sha256FileDigest(path).Hex(); }

}  // namespace srf
