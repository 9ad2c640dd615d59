// Expected-or-error values for everything that reads user input (files, scenes, parameters).
// An Error names where the problem is (file, line, field) and why; the command line prints
// Error::message() and exits with status 2. The simulation step never throws (see world/status).
#pragma once

#include <cassert>
#include <cstdio>
#include <optional>
#include <string>
#include <utility>
#include <variant>

namespace toonfem {

struct Error {
  std::string reason;  ///< what is wrong, in words a user understands
  std::string file;    ///< the file it came from, if any
  int line = 0;        ///< 1-based line in that file, 0 if not applicable
  std::string field;   ///< the scene key or parameter name, e.g. "bodies[0].material.poisson_ratio"

  /// "file:line: field: reason", leaving out what is unknown.
  std::string message() const {
    std::string m;
    if (!file.empty()) m += file + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": ";
    if (!field.empty()) m += field + ": ";
    return m + reason;
  }
  Error&& in_file(std::string f) && { if (file.empty()) file = std::move(f); return std::move(*this); }
  Error&& at_field(const std::string& prefix) && {
    field = field.empty() ? prefix : prefix + "." + field;
    return std::move(*this);
  }
};

/// A value or an Error. Minimal std::expected for C++20.
template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}            // NOLINT: implicit by design
  Result(Error error) : v_(std::move(error)) {}        // NOLINT
  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& value() & { assert(ok()); return std::get<0>(v_); }
  const T& value() const& { assert(ok()); return std::get<0>(v_); }
  T&& value() && { assert(ok()); return std::get<0>(std::move(v_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  const Error& error() const { assert(!ok()); return std::get<1>(v_); }
  Error&& take_error() { assert(!ok()); return std::get<1>(std::move(v_)); }

 private:
  std::variant<T, Error> v_;
};

/// A number as a message shows it: %g (1e+05, 0.25; not 100000.000000).
inline std::string figure(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

/// Result of an operation with no value.
struct Ok {};
using Status = Result<Ok>;

}  // namespace toonfem
