#pragma once
// Validated access to YAML input files. Every error is an InputError whose one-line message
// names the file and the field ("track.yaml: gates[2].center: expected 3 numbers").

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace racer::io {

/// Bad user input: the CLI prints what() on one line and exits with code 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Limits of YAML input files (bounded work): 4 MiB is thousands of gates; 64 levels of
/// nesting are far more than any racer file uses.
inline constexpr std::size_t kMaxYamlFileBytes = std::size_t{4} << 20;
inline constexpr int kMaxYamlDepth = 64;

/// Whole input file when it is a regular file of at most max_bytes; InputError naming the file
/// otherwise (a FIFO, /dev/zero or a directory is rejected before it is opened).
std::string readInputFile(const std::string& file, std::size_t max_bytes);
/// `text` on one line, valid UTF-8 (newlines become spaces, bad bytes '?'): for messages.
std::string oneLine(const std::string& text);
/// %g of v, for range messages.
std::string formatNumber(double v);

class YamlField {
 public:
  YamlField(YAML::Node node, std::string file, std::string path);

  /// Parses a file; throws InputError when it is missing, not a regular file, larger than
  /// kMaxYamlFileBytes, not UTF-8, not valid YAML, has duplicate keys or is nested too deeply.
  static YamlField loadFile(const std::string& file);
  /// The same checks on text already read (`file` names it in messages; used by fuzzing).
  static YamlField loadText(const std::string& text, const std::string& file);

  const std::string& file() const { return file_; }
  const std::string& path() const { return path_; }
  const YAML::Node& node() const { return node_; }
  /// Directory of the file (for resolving relative paths), with trailing '/', or "".
  std::string directory() const;

  bool has(const std::string& key) const;
  /// Required map entry; throws "missing" when absent or null.
  YamlField operator[](const std::string& key) const;
  std::optional<YamlField> optional(const std::string& key) const;

  double asDouble() const;                            ///< finite number
  double asPositive() const;                          ///< finite number > 0
  double asDoubleIn(double lo, double hi) const;      ///< finite number in [lo, hi]
  Eigen::Vector3d asVector3In(double max_abs) const;  ///< 3 numbers, each |x| <= max_abs
  int asInt() const;
  bool asBool() const;
  std::string asString() const;
  Eigen::Vector3d asVector3() const;
  /// Sequence of numbers; expected_size < 0 accepts any length.
  Eigen::VectorXd asVector(int expected_size = -1) const;
  /// Sequence of rows of `cols` numbers; expected_rows < 0 accepts any count.
  Eigen::MatrixXd asMatrix(int expected_rows, int cols) const;
  std::vector<YamlField> asSequence() const;
  /// String naming another input file, resolved relative to this file's directory (absolute
  /// paths kept); fails naming this field when it is not an existing regular file.
  std::string asFilePath() const;

  /// Value with a default when the key is absent.
  double doubleOr(const std::string& key, double fallback) const;
  int intOr(const std::string& key, int fallback) const;
  bool boolOr(const std::string& key, bool fallback) const;
  std::string stringOr(const std::string& key, const std::string& fallback) const;

  [[noreturn]] void fail(const std::string& reason) const;

 private:
  YAML::Node node_;
  std::string file_;
  std::string path_;
};

}  // namespace racer::io

// The CLI (racer::apps) uses these names as its own.
namespace racer::apps {
using io::formatNumber;
using io::InputError;
using io::oneLine;
using io::readInputFile;
using io::YamlField;
}  // namespace racer::apps
