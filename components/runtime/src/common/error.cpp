#include "kestrel/common/error.h"

namespace kestrel {
namespace {
std::string compose(const std::string& source, const std::string& field, const std::string& message,
                    int line) {
  std::string text = source.empty() ? std::string("<input>") : source;
  if (line >= 0) text += ":" + std::to_string(line);
  text += ": ";
  if (!field.empty()) text += field + ": ";
  return text + message;
}
}  // namespace

InputError::InputError(std::string source, std::string field, std::string message, int line)
    : std::runtime_error(compose(source, field, message, line)),
      source_(std::move(source)),
      field_(std::move(field)),
      line_(line) {}

}  // namespace kestrel
