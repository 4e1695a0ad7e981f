#include "support/server_process.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <regex>

#include <absl/strings/str_cat.h>
#include <absl/time/clock.h>
#include <curl/curl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

namespace hivt::testing {

absl::StatusOr<std::unique_ptr<ServerProcess>> ServerProcess::Start(
    const std::vector<std::string>& extra_args) {
  std::vector<std::string> args = {HIVT_SERVER_BINARY};
  for (const char* flag : {"--listen", "--metrics-listen"}) {
    if (std::find(extra_args.begin(), extra_args.end(), flag) == extra_args.end()) {
      args.insert(args.end(), {flag, "127.0.0.1:0"});
    }
  }
  args.insert(args.end(), extra_args.begin(), extra_args.end());
  int pipe_fds[2];
  if (pipe(pipe_fds) != 0) return absl::InternalError("pipe failed");
  const pid_t pid = fork();
  if (pid < 0) return absl::InternalError("fork failed");
  if (pid == 0) {
    dup2(pipe_fds[1], STDERR_FILENO);
    close(pipe_fds[0]);
    close(pipe_fds[1]);
    std::vector<char*> argv;
    for (std::string& arg : args) argv.push_back(arg.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  close(pipe_fds[1]);
  auto process = std::unique_ptr<ServerProcess>(new ServerProcess());
  process->pid_ = pid;
  process->stderr_fd_ = pipe_fds[0];

  const std::regex started(R"(server_started listen=(\S+) metrics=(\S+))");
  std::string log;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < give_up) {
    pollfd fd{process->stderr_fd_, POLLIN, 0};
    if (poll(&fd, 1, 1000) <= 0) continue;
    char buffer[4096];
    const ssize_t n = read(process->stderr_fd_, buffer, sizeof(buffer));
    if (n <= 0) return absl::InternalError(absl::StrCat("hivt-server exited during start:\n", log));
    log.append(buffer, n);
    std::smatch match;
    if (std::regex_search(log, match, started)) {
      process->grpc_address_ = match[1];
      process->metrics_address_ = match[2];
      const int fd_copy = process->stderr_fd_;
      process->log_drain_ = std::thread([fd_copy] {
        char sink[4096];
        while (read(fd_copy, sink, sizeof(sink)) > 0) {
        }
      });
      return process;
    }
  }
  return absl::DeadlineExceededError(absl::StrCat("hivt-server did not start:\n", log));
}

int ServerProcess::SignalAndWait(int signal) {
  if (pid_ <= 0) return -1;
  kill(pid_, signal);
  int status = 0;
  waitpid(pid_, &status, 0);
  pid_ = -1;
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return 128 + WTERMSIG(status);
}

ServerProcess::~ServerProcess() {
  if (pid_ > 0) SignalAndWait(SIGKILL);
  if (log_drain_.joinable()) log_drain_.join();
  if (stderr_fd_ >= 0) close(stderr_fd_);
}

absl::StatusOr<std::string> HttpGet(const std::string& address, const std::string& path) {
  CURL* curl = curl_easy_init();
  if (curl == nullptr) return absl::InternalError("curl_easy_init failed");
  std::string body;
  const std::string url = absl::StrCat("http://", address, path);
  curl_easy_setopt(curl, CURLOPT_URL, url.c_str());
  curl_easy_setopt(curl, CURLOPT_TIMEOUT, 30L);
  curl_easy_setopt(
      curl, CURLOPT_WRITEFUNCTION, +[](char* data, size_t size, size_t count, void* out) {
        static_cast<std::string*>(out)->append(data, size * count);
        return size * count;
      });
  curl_easy_setopt(curl, CURLOPT_WRITEDATA, &body);
  const CURLcode code = curl_easy_perform(curl);
  long http_status = 0;
  curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &http_status);
  curl_easy_cleanup(curl);
  if (code != CURLE_OK)
    return absl::UnavailableError(absl::StrCat(url, ": ", curl_easy_strerror(code)));
  if (http_status != 200) return absl::UnavailableError(absl::StrCat(url, ": HTTP ", http_status));
  return body;
}

double MetricValue(const std::string& metrics, const std::string& series) {
  std::smatch match;
  const std::regex pattern(std::regex_replace(series, std::regex(R"([{}])"), R"(\$&)") +
                           R"( (\S+))");
  return std::regex_search(metrics, match, pattern) ? std::stod(match[1]) : -1.0;
}

std::string ScrapeMetrics(const ServerProcess& server) {
  absl::StatusOr<std::string> metrics = HttpGet(server.metrics_address(), "/metrics");
  EXPECT_TRUE(metrics.ok()) << metrics.status();
  return metrics.ok() ? *metrics : "";
}

void WaitForMetric(const ServerProcess& server, const std::string& series,
                   const std::function<bool(double)>& done) {
  const absl::Time give_up = absl::Now() + absl::Seconds(60);
  while (!done(MetricValue(ScrapeMetrics(server), series)) && absl::Now() < give_up) {
    std::this_thread::yield();
  }
}

}  // namespace hivt::testing
