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

// Reads one JSON error reply: until its body's closing brace, or the connection ends.
std::string read_reply(int fd) {
  std::string got;
  char buffer[4096];
  ssize_t n;
  while (got.find('}') == std::string::npos && (n = recv(fd, buffer, sizeof(buffer), 0)) > 0)
    got.append(buffer, static_cast<size_t>(n));
  return got;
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

// --max-body-bytes bounds what the server holds: a body that would be decoded or streamed past
// it is refused from its headers, before a byte of it is read.
TEST(Robustness, CompressedAndChunkedBodiesAreRefusedBeforeTheyAreRead) {
  test::TestServer server;
  const int fd = connect_to(server.port());
  send_text(fd,
            "POST /v1/sessions HTTP/1.1\r\nHost: robot\r\nContent-Type: application/json\r\n"
            "Content-Encoding: gzip\r\nContent-Length: 4\r\n\r\nabcd");
  std::string reply = read_reply(fd);
  EXPECT_EQ(reply.rfind("HTTP/1.1 415", 0), 0u) << reply;
  EXPECT_NE(reply.find("Content-Encoding gzip is not taken"), std::string::npos) << reply;
  close(fd);

  // A chunked body is refused at its headers: none of its chunks has been sent.
  const int chunked = connect_to(server.port());
  send_text(chunked,
            "POST /v1/sessions HTTP/1.1\r\nHost: robot\r\nContent-Type: application/json\r\n"
            "Transfer-Encoding: chunked\r\n\r\n");
  reply = read_reply(chunked);
  EXPECT_EQ(reply.rfind("HTTP/1.1 411", 0), 0u) << reply;
  EXPECT_NE(reply.find("chunked request bodies are not taken"), std::string::npos) << reply;
  close(chunked);
  // Header values are case-insensitive tokens.
  const int capital = connect_to(server.port());
  send_text(capital,
            "POST /v1/sessions HTTP/1.1\r\nHost: robot\r\nContent-Type: application/json\r\n"
            "Transfer-Encoding: Chunked\r\n\r\n");
  reply = read_reply(capital);
  EXPECT_EQ(reply.rfind("HTTP/1.1 411", 0), 0u) << reply;
  close(capital);
  EXPECT_EQ(server.client().Get("/health")->status, 200);
}

TEST(Robustness, AnOverlongInstructionIs413NotAServerError) {
  serve::ServerOptions options = test::test_server_options();
  options.max_instruction_bytes = 64;
  test::TestServer server(options);
  auto client = server.client();
  const std::string fits(64, 'a'), over(65, 'a');
  auto r = client.Post("/v1/sessions", "{\"instruction\": \"" + over + "\"}", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  EXPECT_NE(r->body.find("the instruction is 65 bytes, more than --max-instruction-bytes 64"),
            std::string::npos)
      << r->body;
  r = client.Post("/v1/sessions", "{\"instruction\": \"" + fits + "\"}", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 201) << r->body;
  options.instruction = over;
  EXPECT_THROW(serve::check_server_options(options), Error);
}
