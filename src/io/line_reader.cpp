#include "io/line_reader.hpp"

#include <algorithm>
#include <fstream>
#include <sstream>

#include "toonfem/io/mesh_io.hpp"

namespace toonfem::io {

Result<LineReader> LineReader::open(const std::string& path, char comment) {
  if (auto s = check_input_file(path); !s) return s.take_error();
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error{"cannot open file", path};
  std::ostringstream s;
  s << in.rdbuf();
  return from_string(s.str(), path, comment);
}

LineReader LineReader::from_string(std::string text, std::string name, char comment) {
  LineReader r;
  r.text_ = std::move(text);
  r.path_ = std::move(name);
  r.comment_ = comment;
  return r;
}

std::size_t LineReader::plausible_count(long count, std::size_t min_bytes_each) const {
  const std::size_t left = pos_ < text_.size() ? text_.size() - pos_ : 0;
  if (count <= 0) return 0;
  return std::min(static_cast<std::size_t>(count), left / min_bytes_each);
}

bool LineReader::next_raw(std::string_view& line) {
  if (pos_ >= text_.size()) return false;
  std::size_t end = text_.find('\n', pos_);
  if (end == std::string::npos) end = text_.size();
  line = std::string_view(text_).substr(pos_, end - pos_);
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  pos_ = end + 1;
  ++line_;
  return true;
}

bool LineReader::next(std::vector<std::string_view>& tokens) {
  std::string_view line;
  while (next_raw(line)) {
    if (comment_ != '\0') {
      const auto c = line.find(comment_);
      if (c != std::string_view::npos) line = line.substr(0, c);
    }
    tokens.clear();
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
      std::size_t j = i;
      while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
      if (j > i) tokens.push_back(line.substr(i, j - i));
      i = j;
    }
    if (!tokens.empty()) return true;
  }
  return false;
}

}  // namespace toonfem::io
