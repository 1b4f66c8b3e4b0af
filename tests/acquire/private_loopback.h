#pragma once
// A network namespace of the test's own, whose loopback carries 127.0.0.1 .. 127.0.0.N: room for
// N fake GigE Vision cameras, one per address (two fakes on one address collide),
// and no port shared with any other process, so tests using it need no RESOURCE_LOCK.
//
// unshare(CLONE_NEWNET) moves the calling thread, and every thread it starts afterwards, into a
// new namespace holding only a loopback that is down; the link is brought up (which gives it
// 127.0.0.1/8) and 127.0.0.2 .. 127.0.0.N are added, as `ip link set lo up; ip addr add
// 127.0.0.K/8 dev lo` would, through rtnetlink. Call it first thing in a test, from the thread
// that will make the fakes and the cameras: threads started before keep the old namespace (the
// sockets they already hold work on, they just cannot reach the new loopback). The namespace
// lasts as long as the process. It needs CAP_SYS_ADMIN (root, as CI runs these tests).

#include <linux/netlink.h>
#include <linux/rtnetlink.h>
#include <net/if.h>
#include <netinet/in.h>
#include <sched.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include <fmt/format.h>

namespace srf::acquire::testing {

namespace netlink_detail {

// One rtnetlink request with its acknowledgement: empty, or what the kernel refused and why.
inline std::string Request(int fd, nlmsghdr* request, const std::string& what) {
  sockaddr_nl kernel{};
  kernel.nl_family = AF_NETLINK;
  if (::sendto(fd, request, request->nlmsg_len, 0, reinterpret_cast<sockaddr*>(&kernel),
               sizeof(kernel)) < 0)
    return fmt::format("{}: sending the rtnetlink request: {}", what, std::strerror(errno));
  alignas(nlmsghdr) char reply[4096];
  const ssize_t n = ::recv(fd, reply, sizeof(reply), 0);
  if (n < 0) return fmt::format("{}: reading the rtnetlink reply: {}", what, std::strerror(errno));
  const auto* h = reinterpret_cast<const nlmsghdr*>(reply);
  if (!NLMSG_OK(h, size_t(n)) || h->nlmsg_type != NLMSG_ERROR)
    return fmt::format("{}: no acknowledgement from the kernel", what);
  const int error = static_cast<const nlmsgerr*>(NLMSG_DATA(h))->error;
  return error == 0 ? "" : fmt::format("{}: {}", what, std::strerror(-error));
}

inline void AddAttribute(nlmsghdr* h, unsigned short type, const void* data, size_t size) {
  auto* a = reinterpret_cast<rtattr*>(reinterpret_cast<char*>(h) + NLMSG_ALIGN(h->nlmsg_len));
  a->rta_type = type;
  a->rta_len = RTA_LENGTH(size);
  std::memcpy(RTA_DATA(a), data, size);
  h->nlmsg_len = NLMSG_ALIGN(h->nlmsg_len) + RTA_ALIGN(a->rta_len);
}

}  // namespace netlink_detail

// Returns an empty string on success, else what failed and why (for the test's failure message).
inline std::string EnterPrivateLoopback(int addresses) {
  using netlink_detail::AddAttribute;
  using netlink_detail::Request;
  if (addresses < 1 || addresses > 254) return fmt::format("{} addresses: 1..254", addresses);
  if (::unshare(CLONE_NEWNET) != 0)
    return fmt::format(
        "unshare(CLONE_NEWNET): {}: a private loopback with 127.0.0.1..{} needs "
        "root (CAP_SYS_ADMIN); run the test as root, as CI does",
        std::strerror(errno), addresses);
  const unsigned lo = ::if_nametoindex("lo");
  if (lo == 0) return "the new network namespace has no loopback device";
  const int fd = ::socket(AF_NETLINK, SOCK_RAW | SOCK_CLOEXEC, NETLINK_ROUTE);
  if (fd < 0) return fmt::format("rtnetlink socket: {}", std::strerror(errno));
  struct {
    nlmsghdr header;
    union {
      ifinfomsg link;
      ifaddrmsg address;
    };
    char attributes[64];
  } req{};
  req.header.nlmsg_len = NLMSG_LENGTH(sizeof(ifinfomsg));
  req.header.nlmsg_type = RTM_NEWLINK;
  req.header.nlmsg_flags = NLM_F_REQUEST | NLM_F_ACK;
  req.link.ifi_family = AF_UNSPEC;
  req.link.ifi_index = int(lo);
  req.link.ifi_flags = IFF_UP;
  req.link.ifi_change = IFF_UP;
  std::string error = Request(fd, &req.header, "bringing lo up");
  for (int k = 2; k <= addresses && error.empty(); ++k) {
    req = {};
    req.header.nlmsg_len = NLMSG_LENGTH(sizeof(ifaddrmsg));
    req.header.nlmsg_type = RTM_NEWADDR;
    req.header.nlmsg_flags = NLM_F_REQUEST | NLM_F_ACK | NLM_F_CREATE | NLM_F_EXCL;
    req.header.nlmsg_seq = uint32_t(k);
    req.address.ifa_family = AF_INET;
    req.address.ifa_prefixlen = 8;
    req.address.ifa_scope = RT_SCOPE_HOST;
    req.address.ifa_index = lo;
    const in_addr_t a = htonl(INADDR_LOOPBACK - 1 + in_addr_t(k));  // 127.0.0.k
    AddAttribute(&req.header, IFA_LOCAL, &a, sizeof(a));
    AddAttribute(&req.header, IFA_ADDRESS, &a, sizeof(a));
    error = Request(fd, &req.header, fmt::format("adding 127.0.0.{}/8 to lo", k));
  }
  ::close(fd);
  return error;
}

}  // namespace srf::acquire::testing
