#pragma once
// A deliberately low-level client of srf view's server for the tests: raw TCP on loopback, HTTP
// requests written by hand and WebSocket frames built byte by byte (RFC 6455), so a test can send
// exactly the malformed input it means to, which a real client library would refuse to make.

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

namespace srf::view::testing {

class RawConnection {
 public:
  explicit RawConnection(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      ::close(fd_);
      fd_ = -1;
    }
  }
  RawConnection(const RawConnection&) = delete;
  RawConnection& operator=(const RawConnection&) = delete;
  ~RawConnection() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool ok() const { return fd_ >= 0; }

  // False when the peer has closed (or reset) the connection.
  bool Send(const std::string& bytes) {
    size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = ::send(fd_, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL);
      if (n <= 0) return false;
      done += size_t(n);
    }
    return true;
  }

  // Up to `n` bytes, waiting at most `timeout_s` for the first; "" at EOF, error or timeout.
  std::string ReadSome(size_t n, double timeout_s) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, int(timeout_s * 1000)) <= 0) return "";
    std::string buf(n, '\0');
    const ssize_t got = ::recv(fd_, buf.data(), n, 0);
    if (got <= 0) return "";
    buf.resize(size_t(got));
    return buf;
  }

  // Exactly n bytes, or nullopt when the connection ends first or `timeout_s` passes.
  std::optional<std::string> ReadExactly(size_t n, double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    std::string out;
    while (out.size() < n) {
      const double left =
          std::chrono::duration<double>(end - std::chrono::steady_clock::now()).count();
      if (left <= 0) return std::nullopt;
      const std::string s = ReadSome(n - out.size(), left);
      if (s.empty()) return std::nullopt;
      out += s;
    }
    return out;
  }

  // An HTTP response's head and body (Content-Length), or the status 0 when none came.
  struct HttpResponse {
    int status = 0;
    std::string head, body;
  };
  HttpResponse ReadResponse(double timeout_s = 10) {
    HttpResponse r;
    std::string data;
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    size_t head_end = std::string::npos;
    while ((head_end = data.find("\r\n\r\n")) == std::string::npos) {
      const double left =
          std::chrono::duration<double>(end - std::chrono::steady_clock::now()).count();
      const std::string s = left > 0 ? ReadSome(65536, left) : "";
      if (s.empty()) return r;
      data += s;
    }
    r.head = data.substr(0, head_end);
    if (r.head.rfind("HTTP/1.1 ", 0) == 0) r.status = std::atoi(r.head.c_str() + 9);
    r.body = data.substr(head_end + 4);
    size_t length = 0;
    for (const char* key : {"Content-Length: ", "content-length: "})
      if (const size_t at = r.head.find(key); at != std::string::npos)
        length = std::stoul(r.head.substr(at + std::char_traits<char>::length(key)));
    if (r.body.size() < length)
      if (auto rest = ReadExactly(length - r.body.size(), timeout_s)) r.body += *rest;
    return r;
  }

 private:
  int fd_ = -1;
};

inline std::string HttpRequest(const std::string& method, const std::string& target,
                               const std::string& body = "", const std::string& extra = "") {
  std::string r = method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\n" + extra;
  if (!body.empty() || method == "POST")
    r += "Content-Length: " + std::to_string(body.size()) + "\r\n";
  return r + "Connection: close\r\n\r\n" + body;
}

// One request on a new connection.
inline RawConnection::HttpResponse Fetch(int port, const std::string& method,
                                         const std::string& target, const std::string& body = "") {
  RawConnection c(port);
  if (!c.ok() || !c.Send(HttpRequest(method, target, body))) return {};
  return c.ReadResponse();
}

inline std::string UpgradeRequest(const std::string& target) {
  return "GET " + target +
         " HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
         "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";
}

// A WebSocket frame as a client sends it: `first` is FIN, RSV and the opcode; masked unless
// `masked` is false; `declared` overrides the payload length field (to lie about it).
inline std::string WsFrame(uint8_t first, const std::string& payload, bool masked = true,
                           std::optional<uint64_t> declared = std::nullopt) {
  std::string f(1, char(first));
  const uint64_t n = declared.value_or(payload.size());
  const uint8_t mask_bit = masked ? 0x80 : 0;
  if (n < 126) {
    f += char(mask_bit | n);
  } else if (n < 65536) {
    f += char(mask_bit | 126);
    f += char(n >> 8);
    f += char(n & 0xff);
  } else {
    f += char(mask_bit | 127);
    for (int i = 7; i >= 0; --i) f += char((n >> (8 * i)) & 0xff);
  }
  const char key[4] = {0x12, 0x34, 0x56, 0x78};
  if (masked) f.append(key, 4);
  for (size_t i = 0; i < payload.size(); ++i)
    f += masked ? char(payload[i] ^ key[i % 4]) : payload[i];
  return f;
}
inline std::string WsText(const std::string& text) { return WsFrame(0x81, text); }

// A frame the server sent (unmasked): opcode and payload, or nullopt at EOF or timeout.
struct WsMessage {
  int opcode = 0;
  std::string payload;
};
inline std::optional<WsMessage> ReadWs(RawConnection& c, double timeout_s = 30) {
  auto head = c.ReadExactly(2, timeout_s);
  if (!head) return std::nullopt;
  WsMessage m;
  m.opcode = uint8_t((*head)[0]) & 0x0f;
  uint64_t n = uint8_t((*head)[1]) & 0x7f;
  if (n >= 126) {
    auto ext = c.ReadExactly(n == 126 ? 2 : 8, timeout_s);
    if (!ext) return std::nullopt;
    n = 0;
    for (char b : *ext) n = (n << 8) | uint8_t(b);
  }
  if (n > (uint64_t(64) << 20)) return std::nullopt;
  auto payload = c.ReadExactly(size_t(n), timeout_s);
  if (!payload) return std::nullopt;
  m.payload = *payload;
  return m;
}

}  // namespace srf::view::testing
