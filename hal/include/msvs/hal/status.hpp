// Errors as values (as ros2_control's hardware_interface::return_type and F Prime's Fw::Success). Every error
// carries a message that names the file, frame, key or value at fault.
#pragma once

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace msvs {

enum class ErrorKind {
  kBadInput,  // malformed file, frame, option or key: exit code 2
  kRuntime,   // hardware or runtime fault: exit code 3
};

struct Error {
  ErrorKind kind = ErrorKind::kBadInput;
  std::string message;
};

inline Error bad_input(std::string message) { return Error{ErrorKind::kBadInput, std::move(message)}; }
inline Error runtime_error(std::string message) { return Error{ErrorKind::kRuntime, std::move(message)}; }

// Process exit code of the contract for an error kind.
inline int exit_code(const Error& e) { return e.kind == ErrorKind::kBadInput ? 2 : 3; }

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}      // NOLINT(google-explicit-constructor)
  Result(Error error) : v_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

  [[nodiscard]] bool ok() const { return std::holds_alternative<T>(v_); }
  explicit operator bool() const { return ok(); }
  T& value() & {
    assert(ok());
    return std::get<T>(v_);
  }
  const T& value() const& {
    assert(ok());
    return std::get<T>(v_);
  }
  T&& value() && {
    assert(ok());
    return std::get<T>(std::move(v_));
  }
  [[nodiscard]] const Error& error() const {
    assert(!ok());
    return std::get<Error>(v_);
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  std::variant<T, Error> v_;
};

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT(google-explicit-constructor)
  [[nodiscard]] bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  [[nodiscard]] const Error& error() const { return error_; }

 private:
  Error error_{};
  bool ok_ = true;
};

inline Status ok_status() { return Status{}; }

}  // namespace msvs
