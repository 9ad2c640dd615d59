// Line-by-line reading of text mesh formats with 1-based line numbers for error messages.
#pragma once

#include <charconv>
#include <string>
#include <string_view>
#include <vector>

#include "toonfem/math/result.hpp"

namespace toonfem::io {

class LineReader {
 public:
  /// Reads the whole file; fails if it cannot be opened. comment: lines from this char on are ignored.
  static Result<LineReader> open(const std::string& path, char comment = '\0');
  static LineReader from_string(std::string text, std::string name, char comment = '\0');

  /// Next line with at least one token (blank and comment-only lines are skipped). False at end.
  bool next(std::vector<std::string_view>& tokens);
  /// Next raw line (not skipping blanks); false at end.
  bool next_raw(std::string_view& line);
  int line() const { return line_; }
  const std::string& path() const { return path_; }

  /// What a reader may reserve for `count` records announced by a header, before the data backs
  /// them: at most as many records of min_bytes_each bytes as the rest of the file can hold
  /// (a header claiming 10¹² nodes in a 1 kB file reserves a few hundred; the reader then
  /// grows as it reads and reports where the file ends).
  std::size_t plausible_count(long count, std::size_t min_bytes_each) const;

  /// An Error at the current line.
  Error error(const std::string& reason) const { return Error{reason, path_, line_}; }

  template <class T>
  Result<T> number(std::string_view token, const char* what) const {
    T value{};
    const char* end = token.data() + token.size();
    auto [ptr, ec] = std::from_chars(token.data(), end, value);
    if (ec != std::errc() || ptr != end)
      return error("expected " + std::string(what) + ", found '" + std::string(token) + "'");
    return value;
  }

 private:
  std::string path_;
  std::string text_;
  std::size_t pos_ = 0;
  int line_ = 0;
  char comment_ = '\0';
};

}  // namespace toonfem::io
