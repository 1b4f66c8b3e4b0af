#pragma once
// Files: atomic writes, whole-file reads, content digests.
//
// Every file srfkit writes goes to a temporary name beside its final path, is flushed with
// fsync, and is renamed into place (then the directory is fsynced), so a crash or a kill never
// leaves a half-written file under its real name, and an existing file is replaced only by a
// complete new one.
//
//   AtomicOutput out("scan/hdr/v000_l00.exr");
//   WriteExr(out.temp_path(), image);   // any writer that takes a path
//   out.Commit();                        // fsync + rename; without it the temp file is removed

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <memory>
#include <string>
#include <string_view>

struct evp_md_ctx_st;  // OpenSSL's EVP_MD_CTX, kept out of this header

namespace srf {

namespace fs = std::filesystem;

class AtomicOutput {
 public:
  explicit AtomicOutput(fs::path final_path);
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  const fs::path& temp_path() const { return temp_path_; }
  const fs::path& final_path() const { return final_path_; }
  // fsyncs the temporary file, renames it to the final path and fsyncs the directory.
  // Throws RuntimeError (disk full, permissions); the temporary is removed on failure.
  void Commit();

 private:
  fs::path final_path_, temp_path_;
  bool committed_ = false;
};

// The rule for a path the user names as an output (a file, or a folder to make): its parent
// folder must exist, so a typo does not make a tree of folders. A command creates only the folder
// it is told to write, and inside it (a scan, a frames folder) whatever it lays out. InputError
// naming `flag` and the missing folder otherwise.
void RequireParentFolder(const fs::path& output, const std::string& flag);

// Writes bytes to path atomically (creating parent folders).
void WriteFileAtomic(const fs::path& path, std::string_view bytes);
// Writes whatever `write` puts on the stream to path atomically, through a 1 MiB buffer: for a
// file too large to hold as one string first (a paper-count scan's manifest). RuntimeError when
// the disk refuses it.
void WriteStreamAtomic(const fs::path& path, const std::function<void(std::ostream&)>& write);
// Reads a whole file; throws InputError naming the path when it is missing or unreadable.
std::string ReadFile(const fs::path& path);

// The one answer to a file or folder the user named that is not there: InputError(path, "", "no
// such file (expected <what>)"), or "a folder, not a file" and the reverse; what: "an animation
// file, configs/anims/*.yaml".
void RequireFile(const fs::path& path, const std::string& what);
void RequireFolder(const fs::path& path, const std::string& what);

// A SHA-256 as its 32 bytes: what the scan's bookkeeping holds for each of its files (55,000 at
// the paper's counts), written as hex only where a person or sha256sum reads it.
struct Sha256Digest {
  std::array<uint8_t, 32> bytes{};
  std::string Hex() const;  // 64 lower-case hex digits
  // From 64 lower-case hex digits; false (and *out unchanged) for anything else.
  static bool FromHex(std::string_view hex, Sha256Digest* out);
  auto operator<=>(const Sha256Digest&) const = default;
};

// SHA-256 (FIPS 180-4) of bytes or of a file's contents, as lowercase hex. Computed by OpenSSL
// (EVP_sha256), which uses the CPU's SHA extensions where it has them.
std::string Sha256Hex(std::string_view bytes);
std::string Sha256File(const fs::path& path);
Sha256Digest Sha256FileDigest(const fs::path& path);  // the same, as bytes

// Incremental SHA-256: Update any number of times, then Final or FinalHex once. RuntimeError when
// OpenSSL fails (out of memory, a provider configuration without SHA-256).
class Sha256 {
 public:
  Sha256();
  void Update(const void* data, size_t size);
  Sha256Digest Final();
  std::string FinalHex() { return Final().Hex(); }

 private:
  struct CtxDeleter {
    void operator()(evp_md_ctx_st* ctx) const;
  };
  std::unique_ptr<evp_md_ctx_st, CtxDeleter> ctx_;
};

}  // namespace srf
