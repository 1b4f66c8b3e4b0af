#pragma once
// The hostile-input checks of srf view's server (issue 22): every request below must be refused
// with a status, or its socket closed, and the server must still answer afterwards. The same
// checks run against the test frame source (tests/view/server_test.cc, also built with
// AddressSanitizer and UndefinedBehaviorSanitizer by scripts/fuzz) and the real renderer on a
// scan (tests/view/view_scene_test.cc).

#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "tests/view/raw_client.h"

namespace srf::view::testing {

// The scene within 3 s: a server that has just refused a flood of clients may answer 503 for
// the moment it takes to see them gone.
inline void ExpectAlive(int port, const std::string& token, const std::string& after) {
  RawConnection::HttpResponse r;
  for (int i = 0; i < 30; ++i) {
    r = Fetch(port, "GET", "/api/scene?token=" + token);
    if (r.status != 503) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(r.status, 200) << "the server stopped answering after: " << after;
}

// Requests that must get one status each. `duration_s` is the scene's; the state bodies go to
// /api/still, which checks them as the socket does.
inline void CheckRefusedRequests(int port, const std::string& token) {
  const std::string t = "?token=" + token;
  const std::string still = "/api/still" + t;
  std::string deep(20000, '[');
  deep += std::string(20000, ']');
  std::string nine_lights = R"({"lights":[)";
  for (int i = 0; i < 9; ++i) nine_lights += std::string(i ? "," : "") + R"({"intensity":1})";
  nine_lights += "]}";
  struct Case {
    std::string what, method, target, body;
    int status;
  };
  const std::vector<Case> cases = {
      {"no token", "GET", "/", "", 403},
      {"no token on the scene", "GET", "/api/scene", "", 403},
      {"no token on a still", "POST", "/api/still", "{}", 403},
      {"a wrong token", "GET", "/?token=" + std::string(32, '0'), "", 403},
      {"the token less its last digit", "GET", "/?token=" + token.substr(0, 31), "", 403},
      {"the token and one more digit", "GET", "/?token=" + token + "0", "", 403},
      {"an empty token", "GET", "/?token=", "", 403},
      {"the token in another key", "GET", "/?tokens=" + token, "", 403},
      {"a path out of the root", "GET", "/../../etc/passwd" + t, "", 404},
      {"an encoded path out of the root", "GET", "/%2e%2e/%2e%2e/etc/passwd" + t, "", 404},
      {"an absolute path", "GET", "//etc/passwd" + t, "", 404},
      {"a path as the still's format", "POST", still + "&format=../../tmp/x.png", "{}", 400},
      {"a path as the environment", "POST", still, R"({"environment":{"name":"/etc/passwd"}})",
       400},
      {"a path as an animation", "POST", "/api/key" + t, R"({"animation":"/etc/passwd"})", 400},
      {"a huge width", "POST", still, R"({"width":100000000})", 400},
      {"a negative height", "POST", still, R"({"height":-5})", 400},
      {"a fractional width", "POST", still, R"({"width":256.5})", 400},
      {"a width of 2^64", "POST", still, R"({"width":18446744073709551616})", 400},
      {"a number that overflows", "POST", still, R"({"time_s":1e999})", 400},
      {"NaN", "POST", still, R"({"time_s":NaN})", 400},
      {"Infinity", "POST", still, R"({"exposure":Infinity})", 400},
      {"a time past the end", "POST", still, R"({"time_s":1e300})", 400},
      {"a negative time", "POST", still, R"({"time_s":-1})", 400},
      {"nine lights", "POST", still, nine_lights, 400},
      {"a negative intensity", "POST", still, R"({"lights":[{"intensity":-1}]})", 400},
      {"a light a kilometre away", "POST", still, R"({"lights":[{"position_m":[1000,0,0]}]})", 400},
      {"a colour of two numbers", "POST", still, R"({"lights":[{"color":[1,1]}]})", 400},
      {"eye on the look-at point", "POST", still,
       R"({"camera":{"eye_m":[1,0,0],"look_at_m":[1,0,0],"up":[0,0,1],"fov_deg":30}})", 400},
      {"up along the view", "POST", still,
       R"({"camera":{"eye_m":[1,0,0],"look_at_m":[0,0,0],"up":[2,0,0],"fov_deg":30}})", 400},
      {"a field of view of 180", "POST", still,
       R"({"camera":{"eye_m":[1,0,0],"look_at_m":[0,0,0],"up":[0,0,1],"fov_deg":180}})", 400},
      {"a camera without its up", "POST", still, R"({"camera":{"eye_m":[1,0,0]}})", 400},
      {"k of a million", "POST", still, R"({"k_views":1000000})", 400},
      {"a string for k", "POST", still, R"({"k_lamps":"4"})", 400},
      {"too many warp amounts", "POST", still, R"({"warp_amounts":[1,1,1,1,1,1,1,1,1]})", 400},
      {"a warp amount of 1e9", "POST", still, R"({"warp_amounts":[1e9]})", 400},
      {"an unknown preset", "POST", still, R"({"preset":"ultra"})", 400},
      {"an unknown key", "POST", still, R"({"rm":"-rf"})", 400},
      {"an unknown nested key", "POST", still, R"({"environment":{"file":"x.exr"}})", 400},
      {"truncated JSON", "POST", still, R"({"time_s":)", 400},
      {"not an object", "POST", still, "[1,2,3]", 400},
      {"20000 nested arrays", "POST", still, deep, 400},
      {"bytes that are not UTF-8", "POST", still, "\xff\xfe\x80{", 400},
      {"a NUL in a string", "POST", still, std::string("{\"preset\":\"fa\0st\"}", 18), 400},
      {"DELETE", "DELETE", "/" + t, "", 405},
      {"a GET of a still", "GET", still, "", 405},
      {"an unknown page", "GET", "/admin" + t, "", 404},
  };
  for (const Case& c : cases) {
    const auto r = Fetch(port, c.method, c.target, c.body);
    EXPECT_EQ(r.status, c.status) << c.what << ": " << r.head << "\n" << r.body;
    ExpectAlive(port, token, c.what);
  }
}

// Bodies and heads past the limits, and requests that are not HTTP.
inline void CheckOversizedAndMalformed(int port, const std::string& token) {
  {
    RawConnection c(port);
    ASSERT_TRUE(c.ok());
    const size_t ten_mb = size_t(10) << 20;
    c.Send("POST /api/still?token=" + token + " HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: " +
           std::to_string(ten_mb) + "\r\n\r\n");
    const std::string chunk(1 << 16, '{');
    for (size_t sent = 0; sent < ten_mb; sent += chunk.size())
      if (!c.Send(chunk)) break;  // the server may stop reading once it has answered
    EXPECT_EQ(c.ReadResponse().status, 413) << "a 10 MB body";
  }
  ExpectAlive(port, token, "a 10 MB body");
  {
    RawConnection c(port);
    c.Send("GET /?token=" + token +
           " HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: " + std::string(100000, 'a') + "\r\n\r\n");
    EXPECT_EQ(c.ReadResponse().status, 413) << "a 100 kB header";
  }
  ExpectAlive(port, token, "a 100 kB header");
  for (const std::string& junk :
       {std::string("GARBAGE\r\n\r\n"), std::string("GET / HTTP/9.9\r\n\r\n"),
        std::string("\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03", 11) + std::string(64, 'x'),
        std::string("GET /?token=x HTTP/1.1\r\nContent-Length: -1\r\n\r\n")}) {
    RawConnection c(port);
    c.Send(junk);
    const auto r = c.ReadResponse();
    EXPECT_TRUE(r.status == 400 || r.status == 403)
        << "junk " << junk.substr(0, 20) << ": " << r.head;
    ExpectAlive(port, token, "junk " + junk.substr(0, 20));
  }
}

// 100 clients at once, each with a request, then 100 WebSocket handshakes at once.
inline void CheckManyClients(int port, const std::string& token, int max_clients) {
  {
    std::vector<std::unique_ptr<RawConnection>> cs;
    for (int i = 0; i < 100; ++i) {
      cs.push_back(std::make_unique<RawConnection>(port));
      cs.back()->Send(HttpRequest("GET", "/api/scene?token=" + token));
    }
    int ok = 0, busy = 0;
    for (auto& c : cs) {
      const int s = c->ReadResponse().status;
      ok += s == 200;
      busy += s == 503;
    }
    EXPECT_EQ(ok + busy, 100) << "every one of 100 clients gets 200 or 503";
    EXPECT_GT(ok, 0);
  }
  ExpectAlive(port, token, "100 clients");
  {
    std::vector<std::unique_ptr<RawConnection>> cs;
    for (int i = 0; i < 100; ++i) {
      cs.push_back(std::make_unique<RawConnection>(port));
      cs.back()->Send(UpgradeRequest("/ws?token=" + token));
    }
    int upgraded = 0, busy = 0;
    for (auto& c : cs) {
      const int s = c->ReadResponse().status;
      upgraded += s == 101;
      busy += s == 503;
    }
    EXPECT_EQ(upgraded, max_clients) << "as many sockets as the server takes";
    EXPECT_EQ(upgraded + busy, 100);
  }
  ExpectAlive(port, token, "100 WebSocket handshakes");
}

// Frames RFC 6455 forbids, each on a fresh socket: the server must close that socket.
inline void CheckMalformedFrames(int port, const std::string& token) {
  struct Bad {
    std::string what, frame;
  };
  const std::vector<Bad> bad = {
      {"an unmasked client frame", WsFrame(0x81, "{}", false)},
      {"a reserved bit set", WsFrame(0xc1, "{}")},
      {"a reserved opcode", WsFrame(0x83, "{}")},
      {"a length of 2^63", WsFrame(0x81, "", true, uint64_t(1) << 63)},
      {"a length past the limit", WsFrame(0x81, "", true, uint64_t(1) << 30)},
      {"a fragmented ping", WsFrame(0x09, "x")},
      {"a 200-byte ping", WsFrame(0x89, std::string(200, 'p'))},
      {"text that is not UTF-8", WsFrame(0x81, "\xff\xfe\xfd")},
      {"a continuation without a start", WsFrame(0x80, "{}")},
      {"a 70 kB message", WsFrame(0x81, std::string(70000, ' '))},
  };
  for (const Bad& b : bad) {
    RawConnection c(port);
    ASSERT_TRUE(c.Send(UpgradeRequest("/ws?token=" + token)));
    ASSERT_EQ(c.ReadResponse().status, 101) << b.what;
    c.Send(b.frame);
    // A close frame, or the end of the connection, within a few seconds.
    bool closed = false;
    for (int i = 0; i < 4 && !closed; ++i) {
      const auto m = ReadWs(c, 5);
      closed = !m || m->opcode == 8;
    }
    EXPECT_TRUE(closed) << b.what << ": the socket stayed open";
    ExpectAlive(port, token, b.what);
  }
  {
    RawConnection c(port);
    c.Send(UpgradeRequest("/ws"));
    EXPECT_EQ(c.ReadResponse().status, 403) << "a handshake without the token";
  }
  {
    RawConnection c(port);
    c.Send(UpgradeRequest("/ws?token=" + std::string(32, 'f')));
    EXPECT_EQ(c.ReadResponse().status, 403) << "a handshake with a wrong token";
  }
  ExpectAlive(port, token, "handshakes without the token");
}

// Messages that are well-formed WebSocket but bad requests: each answered with an error message,
// the socket kept open.
inline void CheckBadMessages(int port, const std::string& token) {
  RawConnection c(port);
  ASSERT_TRUE(c.Send(UpgradeRequest("/ws?token=" + token)));
  ASSERT_EQ(c.ReadResponse().status, 101);
  const std::vector<std::string> bad = {
      "not json",
      "{}",
      R"({"type":"render"})",
      R"({"type":"render","seq":-1})",
      R"({"type":"render","seq":7,"quality":"ultra"})",
      R"({"type":"render","seq":8,"state":{"width":1e9}})",
      R"({"type":"render","seq":9,"state":{"lights":[{"intensity":1e300}]}})",
      R"({"type":"delete","seq":10})",
  };
  for (const std::string& m : bad) {
    ASSERT_TRUE(c.Send(WsText(m)));
    const auto reply = ReadWs(c, 10);
    ASSERT_TRUE(reply) << m << ": no answer";
    EXPECT_EQ(reply->opcode, 1) << m;
    EXPECT_NE(reply->payload.find("\"type\":\"error\""), std::string::npos) << reply->payload;
  }
  c.Send(WsFrame(0x82, "binary"));
  const auto reply = ReadWs(c, 10);
  ASSERT_TRUE(reply);
  EXPECT_NE(reply->payload.find("text message"), std::string::npos) << reply->payload;
  ExpectAlive(port, token, "bad socket messages");
}

inline void RunHostileChecks(int port, const std::string& token, int max_clients) {
  CheckRefusedRequests(port, token);
  CheckOversizedAndMalformed(port, token);
  CheckManyClients(port, token, max_clients);
  CheckMalformedFrames(port, token);
  CheckBadMessages(port, token);
}

}  // namespace srf::view::testing
