// Error types that carry where bad input came from, so every message names the file
// and field (and line where known) and callers can map them to exit codes.
#pragma once

#include <stdexcept>
#include <string>

namespace kestrel {

/// Bad input data: a corrupt image, a malformed YAML/calibration file, a NaN pose.
/// what() is "<source>[:<line>]: <field>: <message>" (parts omitted when unknown).
class InputError : public std::runtime_error {
 public:
  InputError(std::string source, std::string field, std::string message, int line = -1);
  const std::string& source() const { return source_; }
  const std::string& field() const { return field_; }
  int line() const { return line_; }

 private:
  std::string source_;
  std::string field_;
  int line_;
};

}  // namespace kestrel
