// Clients that misbehave at the socket level: the server drops them after its read timeout
// and keeps serving everyone else.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>

#include "serve-support.h"

using namespace edgevln;

namespace {

int connect_to(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  EXPECT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)), 0);
  timeval limit{10, 0};  // the test's own guard
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &limit, sizeof(limit));
  return fd;
}

void send_text(int fd, const std::string& text) {
  ASSERT_EQ(send(fd, text.data(), text.size(), MSG_NOSIGNAL), static_cast<ssize_t>(text.size()));
}

// Reads until the server closes the connection; returns what came and how long it took.
std::pair<std::string, double> read_until_closed(int fd) {
  const auto start = std::chrono::steady_clock::now();
  std::string got;
  char buffer[4096];
  ssize_t n;
  while ((n = recv(fd, buffer, sizeof(buffer), 0)) > 0) got.append(buffer, static_cast<size_t>(n));
  EXPECT_EQ(n, 0) << "the server should close the connection, not stall it";
  return {got, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()};
}

}  // namespace

TEST(Robustness, StalledHeadersAreDroppedAfterTheReadTimeout) {
  test::TestServer server;  // read timeout 1 s
  const int fd = connect_to(server.port());
  send_text(fd, "POST /eval_vln HTTP/1.1\r\nHost: robot\r\nContent-Ty");
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  // Others are served while the slow client holds its connection.
  auto client = server.client();
  const auto health = client.Get("/health");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  const auto [reply, seconds] = read_until_closed(fd);
  EXPECT_LT(seconds, 3.5);  // read timeout 1 s, then the keep-alive wait as long
  if (!reply.empty()) {
    EXPECT_EQ(reply.rfind("HTTP/1.1 4", 0), 0u) << reply;
  }
  close(fd);
}

TEST(Robustness, ABodyShorterThanItsLengthIsDroppedAfterTheReadTimeout) {
  test::TestServer server;
  const int fd = connect_to(server.port());
  send_text(fd,
            "POST /v1/sessions HTTP/1.1\r\nHost: robot\r\nContent-Type: application/json\r\n"
            "Content-Length: 1000\r\n\r\n{\"instruction\": ");
  const auto [reply, seconds] = read_until_closed(fd);
  EXPECT_LT(seconds, 3.5);  // read timeout 1 s, then the keep-alive wait as long
  if (!reply.empty()) {
    EXPECT_EQ(reply.rfind("HTTP/1.1 4", 0), 0u) << reply;
  }
  close(fd);
  auto client = server.client();
  EXPECT_EQ(test::body_of(client.Get("/health"))["sessions"], 0) << "nothing half-created";
}

TEST(Robustness, GarbageRequestLineGets400) {
  test::TestServer server;
  const int fd = connect_to(server.port());
  send_text(fd, "\x16\x03\x01 this is not http\r\n\r\n");
  const auto [reply, seconds] = read_until_closed(fd);
  EXPECT_EQ(reply.rfind("HTTP/1.1 400", 0), 0u) << reply;
  close(fd);
  EXPECT_EQ(server.client().Get("/health")->status, 200);
}
