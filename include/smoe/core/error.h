#pragma once
/// Errors in three kinds (STYLE.md): bad input throws smoe::Error with context; broken
/// invariants use SMOE_CHECK* (prints both values); recoverable oddities call Warn().
#include <fmt/format.h>
#include <stdexcept>
#include <string>

namespace smoe {

/// Bad input or an impossible request: the message names the file and element.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& msg) : std::runtime_error(msg) {}
  template <typename... Args>
  Error(fmt::format_string<Args...> f, Args&&... args)
      : std::runtime_error(fmt::format(f, std::forward<Args>(args)...)) {}
};

/// Prints "warning: <msg>" on stderr; thread safe.
void Warn(const std::string& msg);
template <typename... Args>
void Warn(fmt::format_string<Args...> f, Args&&... args) {
  Warn(fmt::format(f, std::forward<Args>(args)...));
}

/// Quiet mode suppresses warnings and progress (tests, library users).
void SetQuiet(bool quiet);
bool IsQuiet();

[[noreturn]] void CheckFailed(const char* file, int line, const std::string& what);

}  // namespace smoe

#define SMOE_CHECK(cond) \
  do { if (!(cond)) ::smoe::CheckFailed(__FILE__, __LINE__, "CHECK(" #cond ") failed"); } while (0)
#define SMOE_CHECK_OP(a, op, b)                                                              \
  do {                                                                                       \
    const auto& smoe_a_ = (a);                                                               \
    const auto& smoe_b_ = (b);                                                               \
    if (!(smoe_a_ op smoe_b_))                                                               \
      ::smoe::CheckFailed(__FILE__, __LINE__,                                                \
                          fmt::format("CHECK(" #a " " #op " " #b ") failed: {} vs {}", smoe_a_, smoe_b_)); \
  } while (0)
#define SMOE_CHECK_EQ(a, b) SMOE_CHECK_OP(a, ==, b)
#define SMOE_CHECK_LT(a, b) SMOE_CHECK_OP(a, <, b)
#define SMOE_CHECK_LE(a, b) SMOE_CHECK_OP(a, <=, b)
#define SMOE_CHECK_GE(a, b) SMOE_CHECK_OP(a, >=, b)
