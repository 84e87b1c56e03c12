// libFuzzer target: the serial console, byte stream to answers: line editing (backspace, Ctrl-C,
// CR/LF), then every completed line dispatched through the verb table against a fake service. No
// line may crash it, every answer is bounded, and nothing but a known verb reaches the service.
#include <cstdlib>

#include "console.hpp"
#include "console_verbs.hpp"

namespace {
struct Target final : msvs::ConsoleTarget {
  msvs::RunConfig cfg;
  void read_status(msvs::LoopStatus& s, msvs::LoopPerf& p) const override {
    s = msvs::LoopStatus{};
    p = msvs::LoopPerf{};
  }
  [[nodiscard]] msvs::RunConfig config() const override { return cfg; }
  void post(msvs::Request) override {}
  msvs::Status post_param(const std::string& k, const std::string& v) override {
    return msvs::set_param(cfg, k, v, true);
  }
  [[nodiscard]] std::string can_report() const override { return "can"; }
  [[nodiscard]] std::string camera_report() const override { return "camera"; }
  [[nodiscard]] std::string version() const override { return "msvs fuzz"; }
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  msvs::Console c;
  Target t;
  std::string echo;
  for (const std::string& line : c.feed(reinterpret_cast<const char*>(data), size, &echo)) {
    const std::string answer = msvs::console_dispatch(t, line);
    if (answer.size() > 1'000'000) std::abort();
  }
  return 0;
}
