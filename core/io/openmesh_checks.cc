// PLY, OFF and STL files checked the way OpenMesh 9 reads them, before it
// reads them (openmesh_io.cc): OpenMesh reserves what headers declare and
// reads bodies with stream extraction that goes on after a failed read, so
// a crafted file can make it allocate gigabytes, loop for hours or crash.
#include "core/io/openmesh_checks.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "absl/strings/strip.h"
#include "core/base/status_macros.h"

namespace nfdt::io_internal {
namespace {

// The lines of a text, one at a time, without copying it.
class Lines {
 public:
  explicit Lines(const std::string& text) : text_(text) {}
  // The next line without its end of line; false at the end of the text.
  bool Next(absl::string_view* line) {
    if (at_ >= text_.size()) return false;
    size_t end = text_.find('\n', at_);
    if (end == std::string::npos) end = text_.size();
    *line = absl::string_view(text_).substr(at_, end - at_);
    at_ = end + 1;
    return true;
  }

 private:
  const std::string& text_;
  size_t at_ = 0;
};

absl::string_view Trim(absl::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) {
    s.remove_prefix(1);
  }
  while (!s.empty() &&
         (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

// A non-negative decimal count made of digits only, or -1.
long Count(absl::string_view word) {
  if (word.empty() || word.size() > 18) return -1;
  long value = 0;
  for (char c : word) {
    if (c < '0' || c > '9') return -1;
    value = value * 10 + (c - '0');
  }
  return value;
}

bool IsPlyType(absl::string_view t) {
  for (const char* known :
       {"char", "uchar", "short", "ushort", "int", "uint", "float", "double",
        "int8", "uint8", "int16", "uint16", "int32", "uint32", "float32",
        "float64"}) {
    if (t == known) return true;
  }
  return false;
}

// True for the keywords of text OFF with 3D vertices: [ST][C][N][4]OFF.
bool IsOffKeyword(absl::string_view word) {
  if (absl::StartsWith(word, "ST")) word.remove_prefix(2);
  for (char optional : {'C', 'N', '4'}) {
    if (!word.empty() && word.front() == optional) word.remove_prefix(1);
  }
  return word == "OFF";
}

// What a text OFF holds per vertex and face besides positions and indices,
// from its keyword ([ST][C][N][4]OFF).
struct OffLayout {
  bool normals = false;      // N: three more numbers per vertex
  bool face_colors = false;  // C: the rest of each face's line is its colour
};

OffLayout OffLayoutOf(absl::string_view keyword) {
  if (absl::StartsWith(keyword, "ST")) keyword.remove_prefix(2);
  OffLayout layout;
  if (absl::ConsumePrefix(&keyword, "C")) layout.face_colors = true;
  if (absl::ConsumePrefix(&keyword, "N")) layout.normals = true;
  return layout;
}

// The whitespace-separated words of a text from a position on, with the
// line each is on; SkipLine drops the rest of the current line, as
// std::getline after a stream extraction does.
class Words {
 public:
  Words(const std::string& text, size_t at, int line)
      : text_(text), at_(at), line_(line) {}
  bool Next(absl::string_view* word) {
    while (at_ < text_.size() && IsSpace(text_[at_])) {
      if (text_[at_] == '\n') ++line_;
      ++at_;
    }
    if (at_ >= text_.size()) return false;
    const size_t start = at_;
    while (at_ < text_.size() && !IsSpace(text_[at_])) ++at_;
    *word = absl::string_view(text_).substr(start, at_ - start);
    return true;
  }
  void SkipLine() {
    while (at_ < text_.size() && text_[at_] != '\n') ++at_;
    if (at_ < text_.size()) {
      ++at_;
      ++line_;
    }
  }
  int line() const { return line_; }

 private:
  static bool IsSpace(char c) {
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' ||
           c == '\f';
  }
  const std::string& text_;
  size_t at_;
  int line_;
};

// True for a decimal number that `std::istream >> float` reads whole and
// within float's range: [+-](digits[.digits]|.digits)[(e|E)[+-]digits].
bool IsStreamFloat(absl::string_view word) {
  size_t i = 0;
  auto digits = [&] {
    const size_t from = i;
    while (i < word.size() && word[i] >= '0' && word[i] <= '9') ++i;
    return i - from;
  };
  if (i < word.size() && (word[i] == '+' || word[i] == '-')) ++i;
  size_t mantissa = digits();
  if (i < word.size() && word[i] == '.') {
    ++i;
    mantissa += digits();
  }
  if (mantissa == 0) return false;
  if (i < word.size() && (word[i] == 'e' || word[i] == 'E')) {
    ++i;
    if (i < word.size() && (word[i] == '+' || word[i] == '-')) ++i;
    if (digits() == 0) return false;
  }
  if (i != word.size() || word.size() > 64) return false;
  const std::string text(word);
  return std::fabs(std::strtod(text.c_str(), nullptr)) <= 3.4e38;
}

// The OFF body walked the way OpenMesh's text reader walks it (stream
// extraction, word by word): per vertex three numbers (six with normals),
// then the rest of the line; per face a size and that many indices (then the
// rest of the line with face colours). OpenMesh reads sizes and indices into
// unsigned ints and goes on after a failed read with the last size it read,
// so a negative word ("-11": 2^32 - 11 corners) or a word it cannot read
// makes it push corners until memory runs out. Every vertex and face the
// header declares must therefore be there, in numbers it reads whole: sizes
// 3 to max_face_corners, indices below the vertex count. What follows the
// last face is not read.
absl::Status CheckOffBody(const std::string& bytes, int counts_line,
                          const OffLayout& layout, const DeclaredCounts& counts,
                          const std::string& path, const ReadLimits& limits) {
  size_t at = 0;
  for (int n = 0; n < counts_line && at < bytes.size(); ++n) {
    at = std::min(bytes.find('\n', at), bytes.size() - 1) + 1;
  }
  Words words(bytes, at, counts_line + 1);
  absl::string_view word;
  const int per_vertex = layout.normals ? 6 : 3;
  for (long v = 0; v < counts.vertices; ++v) {
    for (int k = 0; k < per_vertex; ++k) {
      if (!words.Next(&word)) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": the file ends inside vertex ", v, " of the ",
                         counts.vertices, " the OFF header declares"));
      }
      if (!IsStreamFloat(word)) {
        return absl::InvalidArgumentError(absl::StrCat(
            path, ":", words.line(), ": vertex ", v, ": '", word.substr(0, 30),
            "' is not a decimal number within float range"));
      }
    }
    words.SkipLine();
  }
  for (long f = 0; f < counts.faces; ++f) {
    long size = 0;
    for (long k = 0; k <= size; ++k) {
      if (!words.Next(&word)) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": the file ends inside face ", f, " of the ",
                         counts.faces, " the OFF header declares"));
      }
      const long value = Count(word);
      if (k == 0) {
        if (value < 3 || value > limits.max_face_corners) {
          return absl::InvalidArgumentError(absl::StrCat(
              path, ":", words.line(), ": face ", f, ": size '",
              word.substr(0, 30), "' is not a whole number from 3 to ",
              limits.max_face_corners));
        }
        size = value;
      } else if (value < 0 || value >= counts.vertices) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ":", words.line(), ": face ", f, ": index '",
                         word.substr(0, 30), "' is not a vertex number below ",
                         counts.vertices));
      }
    }
    if (layout.face_colors) words.SkipLine();
  }
  return absl::OkStatus();
}

// PLY header grammar, what OpenMesh 9 reads:
//   ply / format (ascii|binary_little_endian|binary_big_endian) 1.0 /
//   comment ... / obj_info ... / element NAME COUNT / property TYPE NAME /
//   property list TYPE TYPE NAME / end_header,
// printable ASCII only, properties after an element, vertex and face once.
// OpenMesh's header parser loops forever or crashes on some malformed
// headers and takes a count from wherever the next token is (the next line,
// say), and it reads obj_info lines word by word as keywords, so anything
// outside the grammar, and an obj_info word that is a keyword, is refused.
struct PlyProperty {
  std::string name;
  std::string type;        // of a scalar, or of a list's entries
  std::string count_type;  // of a list's count; empty for a scalar
  bool list() const { return !count_type.empty(); }
};
struct PlyElement {
  std::string name;
  long count = 0;
  std::vector<PlyProperty> properties;
};
struct PlyHeader {
  DeclaredCounts counts;
  bool binary = false;
  bool big_endian = false;
  size_t body = 0;    // offset of the body's first byte
  int body_line = 0;  // its line (1-based)
  std::vector<PlyElement> elements;
};

absl::StatusOr<PlyHeader> PlyHeaderOf(const std::string& bytes,
                                      const std::string& path) {
  PlyHeader header;
  DeclaredCounts& counts = header.counts;
  Lines lines(bytes);
  absl::string_view line;
  int number = 0;
  // Where OpenMesh's stream stands after the header line before the current
  // one: after its last word, or after a comment's end of line.
  size_t after_previous = 0;
  while (lines.Next(&line)) {
    ++number;
    const size_t line_start = static_cast<size_t>(line.data() - bytes.data());
    const size_t line_end = line_start + line.size();  // at its '\n'
    line = Trim(line);
    const auto refuse = [&](const char* why) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": PLY header line ", number, " ", why));
    };
    for (char c : line) {
      if (c < 0x20 && c != '\t') return refuse("holds a control character");
      if (static_cast<unsigned char>(c) >= 0x7f) {
        return refuse("holds a non-ASCII byte");
      }
    }
    std::vector<absl::string_view> words =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    const size_t after_line =
        line.empty()
            ? after_previous
            : static_cast<size_t>(line.data() - bytes.data()) + line.size();
    if (number == 1) {
      if (line != "ply") return refuse("is not 'ply'");
      continue;
    }
    if (number == 2) {
      if (words.size() != 3 || words[0] != "format" ||
          (words[1] != "ascii" && words[1] != "binary_little_endian" &&
           words[1] != "binary_big_endian") ||
          words[2] != "1.0") {
        return refuse(
            "is not 'format ascii|binary_little_endian|"
            "binary_big_endian 1.0'");
      }
      header.binary = words[1] != "ascii";
      header.big_endian = words[1] == "binary_big_endian";
      after_previous = after_line;
      continue;
    }
    if (line == "end_header") {
      if (counts.vertices < 0) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": PLY header has no vertex element"));
      }
      if (counts.faces < 0) counts.faces = 0;  // a point cloud
      header.body = std::min(line_end + 1, bytes.size());
      header.body_line = number + 1;
      // OpenMesh starts a binary body 12 bytes ("\nend_header\n", 14 with
      // "\r\n") after its stream position before the keyword.
      if (header.binary) {
        const bool crlf = bytes.compare(after_previous, 2, "\r\n") == 0;
        if (after_previous + (crlf ? 14 : 12) != header.body) {
          return refuse(
              "('end_header') must be alone on its line, after a line "
              "that is not a comment and ends in no spaces (OpenMesh "
              "would read the binary body from another byte)");
        }
      }
      return header;
    }
    if (words.empty()) {
      after_previous = after_line;
      continue;
    }
    if (words[0] == "comment") {
      after_previous = std::min(line_end + 1, bytes.size());
      continue;
    }
    if (words[0] == "obj_info") {
      for (absl::string_view word : words) {
        if (word == "element" || word == "property" || word == "comment" ||
            word == "end_header" || word == "format" || word == "ply") {
          return refuse("is an obj_info line holding a PLY keyword");
        }
      }
      after_previous = after_line;
      continue;
    }
    after_previous = after_line;
    if (words[0] == "property") {
      const bool scalar = words.size() == 3 && IsPlyType(words[1]);
      const bool list = words.size() == 5 && words[1] == "list" &&
                        IsPlyType(words[2]) && IsPlyType(words[3]);
      if (!scalar && !list) {
        return refuse(
            "is not 'property TYPE NAME' or 'property list TYPE "
            "TYPE NAME'");
      }
      if (header.elements.empty()) {
        return refuse("is a property outside an element");
      }
      PlyProperty property;
      property.name = std::string(words.back());
      property.type = std::string(scalar ? words[1] : words[3]);
      if (list) property.count_type = std::string(words[2]);
      header.elements.back().properties.push_back(std::move(property));
      continue;
    }
    if (words[0] != "element") return refuse("is not a PLY header line");
    const long n = words.size() == 3 ? Count(words[2]) : -1;
    if (n < 0 || n > std::numeric_limits<uint32_t>::max()) {
      return refuse("is not 'element NAME COUNT' (COUNT below 2^32)");
    }
    header.elements.push_back(PlyElement{std::string(words[1]), n, {}});
    long* into = words[1] == "vertex" ? &counts.vertices
                 : words[1] == "face" ? &counts.faces
                                      : nullptr;
    if (into == nullptr) continue;
    if (*into >= 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": PLY header declares the ", words[1], " element twice"));
    }
    *into = n;
  }
  return absl::InvalidArgumentError(
      absl::StrCat(path, ": PLY header has no end_header line"));
}

// Bytes of a PLY scalar type.
int PlySize(const std::string& type) {
  if (type == "char" || type == "uchar" || type == "int8" || type == "uint8") {
    return 1;
  }
  if (type == "short" || type == "ushort" || type == "int16" ||
      type == "uint16") {
    return 2;
  }
  if (type == "double" || type == "float64") return 8;
  return 4;
}
bool IsPlyFloat(const std::string& type) {
  return type == "float" || type == "float32" || type == "double" ||
         type == "float64";
}
bool IsPlySigned(const std::string& type) {
  return type == "char" || type == "short" || type == "int" || type == "int8" ||
         type == "int16" || type == "int32";
}

// One value of a PLY body, as OpenMesh reads it: a word of a text body or
// the bytes of a binary one.
class PlyValues {
 public:
  PlyValues(const std::string& bytes, const PlyHeader& header)
      : bytes_(bytes),
        binary_(header.binary),
        big_endian_(header.big_endian),
        words_(bytes, header.body, header.body_line),
        at_(header.body) {}

  // The next value; false at the end of the body. `word` is the text (for
  // a text body), `value` the number of an integer type (binary).
  bool Next(const std::string& type, absl::string_view* word, int64_t* value) {
    if (!binary_) return words_.Next(word);
    const int size = PlySize(type);
    if (at_ + size > bytes_.size()) return false;
    uint64_t bits = 0;
    for (int k = 0; k < size; ++k) {
      const uint64_t byte = static_cast<unsigned char>(
          bytes_[at_ + (big_endian_ ? k : size - 1 - k)]);
      bits = (bits << 8) | byte;
    }
    at_ += size;
    if (IsPlySigned(type) && size < 8 && (bits >> (8 * size - 1)) != 0) {
      *value = static_cast<int64_t>(bits) - (int64_t{1} << (8 * size));
    } else {
      *value = static_cast<int64_t>(bits);
    }
    return true;
  }
  bool binary() const { return binary_; }
  // Where the reader is, for messages: "line N" or "byte N".
  std::string Where() const {
    return binary_ ? absl::StrCat("byte ", at_)
                   : absl::StrCat("line ", words_.line());
  }

 private:
  const std::string& bytes_;
  const bool binary_;
  const bool big_endian_;
  Words words_;
  size_t at_;
};

// Whether a text word is a whole number `std::istream >>` reads into an int
// (signed) or an unsigned int (no sign at all: "-1" would wrap).
bool IsStreamInteger(absl::string_view word, bool allow_sign) {
  if (allow_sign && !word.empty() && (word[0] == '-' || word[0] == '+')) {
    word.remove_prefix(1);
  }
  const long n = Count(word);
  return n >= 0 && n <= (allow_sign ? std::numeric_limits<int32_t>::max()
                                    : std::numeric_limits<uint32_t>::max());
}

// The PLY body walked element by element as OpenMesh 9 reads it, up to and
// including the face element (it reads nothing after): every scalar is one
// word or its type's bytes, and the face element's vertex_indices (or
// vertex_index) list is a count and that many indices. OpenMesh reads list
// counts and indices into unsigned ints and goes on after a failed text
// read, so a negative or unreadable word there (or a binary count of 2^31)
// makes it push corners until memory runs out. So: every instance the
// header declares must be there in values OpenMesh reads whole; counts 3 to
// max_face_corners, indices below the vertex count; and what OpenMesh would
// misread is refused: lists other than the face's vertex indices (it reads
// one value of them), properties before that list (it drops them), vertex
// coordinates, normals and texture coordinates of integer types in a binary
// body (it reads no bytes for them), double colours (read as integers).
absl::Status CheckPlyBody(const std::string& bytes, const PlyHeader& header,
                          const std::string& path, const ReadLimits& limits) {
  static const char* const kVertexFloats[] = {"x",  "y", "z", "nx", "ny",
                                              "nz", "u", "s", "v",  "t"};
  static const char* const kColours[] = {
      "red",         "green",         "blue",        "alpha",
      "diffuse_red", "diffuse_green", "diffuse_blue"};
  const auto named = [](const std::string& name, const auto& names) {
    for (const char* n : names) {
      if (name == n) return true;
    }
    return false;
  };
  PlyValues values(bytes, header);
  for (const PlyElement& element : header.elements) {
    const bool face = element.name == "face";
    const bool vertex = element.name == "vertex";
    for (size_t p = 0; p < element.properties.size(); ++p) {
      const PlyProperty& property = element.properties[p];
      const bool indices = face && (property.name == "vertex_indices" ||
                                    property.name == "vertex_index");
      const auto refuse = [&](const std::string& why) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": PLY ", element.name, " property ",
                         property.name, ": ", why));
      };
      if (property.list() && !indices) {
        return refuse(
            "list properties other than the face's vertex_indices are not "
            "read right by OpenMesh");
      }
      if (indices && p != 0) {
        return refuse("must be the face element's first property");
      }
      if (indices &&
          (IsPlyFloat(property.type) || IsPlyFloat(property.count_type))) {
        return refuse("vertex indices and their count must be integers");
      }
      if (named(property.name, kColours) &&
          (property.type == "double" || property.type == "float64")) {
        return refuse("double colours are read as integers by OpenMesh");
      }
      if (header.binary && vertex && named(property.name, kVertexFloats) &&
          !IsPlyFloat(property.type)) {
        return refuse("must be float or double in a binary PLY");
      }
    }
    absl::string_view word;
    int64_t number = 0;
    for (long i = 0; i < element.count; ++i) {
      for (const PlyProperty& property : element.properties) {
        const auto fail = [&](const std::string& what) {
          return absl::InvalidArgumentError(
              absl::StrCat(path, ": PLY ", element.name, " ", i, " (",
                           values.Where(), "): ", what));
        };
        const auto next = [&](const std::string& type) -> absl::Status {
          if (!values.Next(type, &word, &number)) {
            return fail(
                absl::StrCat("the file ends inside its ", property.name));
          }
          if (values.binary()) return absl::OkStatus();
          const bool ok = IsPlyFloat(type) ? IsStreamFloat(word)
                                           : IsStreamInteger(word, true);
          if (!ok) {
            return fail(absl::StrCat(property.name, " '", word.substr(0, 30),
                                     "' is not a ", type, " OpenMesh reads"));
          }
          return absl::OkStatus();
        };
        if (!property.list()) {
          NFDT_RETURN_IF_ERROR(next(property.type));
          continue;
        }
        NFDT_RETURN_IF_ERROR(next(property.count_type));
        const int64_t corners = values.binary() ? number : Count(word);
        if (corners < 3 || corners > limits.max_face_corners) {
          return fail(
              absl::StrCat("corner count ",
                           values.binary() ? absl::StrCat(number)
                                           : std::string(word.substr(0, 30)),
                           " is not from 3 to ", limits.max_face_corners));
        }
        for (int64_t c = 0; c < corners; ++c) {
          NFDT_RETURN_IF_ERROR(next(property.type));
          const int64_t index = values.binary() ? number : Count(word);
          if (index < 0 || index >= header.counts.vertices) {
            return fail(absl::StrCat(
                "index ",
                values.binary() ? absl::StrCat(number)
                                : std::string(word.substr(0, 30)),
                " is not a vertex number below ", header.counts.vertices));
          }
        }
      }
    }
    if (face) break;
  }
  return absl::OkStatus();
}

// OFF: the keyword alone on the first line, then "nv nf ne" on the next.
// OpenMesh reads exactly that (a comment before the counts makes it read
// none; counts on the keyword's line, or a keyword it does not know, and it
// takes counts from elsewhere), so nothing else is accepted: digits only,
// printable ASCII, no binary OFF.
struct OffHeader {
  DeclaredCounts counts;
  int counts_line = 0;  // the line the counts are on (1-based)
  OffLayout layout;
};

absl::StatusOr<OffHeader> OffHeaderOf(const std::string& bytes,
                                      const std::string& path) {
  Lines lines(bytes);
  absl::string_view line;
  std::vector<absl::string_view> words;
  absl::string_view keyword;
  int counts_line = 0;
  for (int number = 1; number <= 2 && lines.Next(&line); ++number) {
    line = Trim(line);
    for (char c : line) {
      if ((c < 0x20 && c != '\t') || static_cast<unsigned char>(c) >= 0x7f) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": OFF header line ", number,
                         " holds a byte that is not "
                         "printable ASCII"));
      }
    }
    std::vector<absl::string_view> these =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (number == 1) {
      if (these.empty() || !IsOffKeyword(these[0])) {
        return absl::InvalidArgumentError(absl::StrCat(
            path,
            ": first line is not an OFF keyword ([ST][C][N][4]OFF; "
            "nOFF and binary OFF are not read)"));
      }
      if (these.size() > 1) {
        return absl::InvalidArgumentError(absl::StrCat(
            path,
            ": the OFF keyword must be alone on the first line (OpenMesh "
            "reads the counts from the next line only)"));
      }
      keyword = these[0];
      continue;
    }
    words = these;
    counts_line = number;
    break;
  }
  DeclaredCounts counts;
  if (words.size() == 3 && Count(words[2]) >= 0) {
    counts.vertices = Count(words[0]);
    counts.faces = Count(words[1]);
  }
  if (counts.vertices < 0 || counts.faces < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        path,
        ": OFF counts are not 'vertices faces edges' right after the "
        "keyword"));
  }
  return OffHeader{counts, counts_line, OffLayoutOf(keyword)};
}

// STL: a binary file is an 80-byte header, a uint32 triangle count and 50
// bytes per triangle; anything else is read as text (bounded by its size).
DeclaredCounts StlCounts(const std::string& bytes) {
  DeclaredCounts counts;
  if (bytes.size() < 84) return counts;
  uint32_t triangles = 0;
  std::memcpy(&triangles, bytes.data() + 80, sizeof(triangles));
  if (bytes.size() == 84 + 50 * static_cast<uint64_t>(triangles)) {
    counts.faces = static_cast<long>(triangles);
    counts.vertices = 3 * counts.faces;  // corners before merging
  }
  return counts;
}

}  // namespace

absl::StatusOr<DeclaredCounts> CheckOpenMeshInput(const std::string& bytes,
                                                  const std::string& ext,
                                                  const std::string& path,
                                                  const ReadLimits& limits) {
  DeclaredCounts counts;
  OffHeader off;
  PlyHeader ply;
  if (ext == "ply") {
    NFDT_ASSIGN_OR_RETURN(ply, PlyHeaderOf(bytes, path));
    counts = ply.counts;
  } else if (ext == "off") {
    NFDT_ASSIGN_OR_RETURN(off, OffHeaderOf(bytes, path));
    counts = off.counts;
  } else {
    counts = StlCounts(bytes);
  }
  if (ext != "stl" && (counts.vertices < 0 || counts.faces < 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": header declares ", counts.vertices,
                     " vertices and ", counts.faces, " faces"));
  }
  // Binary STL lists every triangle's 3 corners before merging them.
  const int64_t vertex_limit =
      ext == "stl" ? 3 * limits.max_faces : limits.max_vertices;
  NFDT_RETURN_IF_ERROR(
      CheckLimit(path, counts.vertices, vertex_limit, "vertices"));
  NFDT_RETURN_IF_ERROR(CheckLimit(path, counts.faces, limits.max_faces,
                                  ext == "stl" ? "triangles" : "faces"));
  // A text vertex takes at least 6 bytes ("0 0 0\n"), a face at least 8
  // ("3 0 1 2\n"); OpenMesh loops over declared counts its body lacks.
  if (ext == "off" && static_cast<double>(bytes.size()) <
                          6.0 * counts.vertices + 8.0 * counts.faces) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": ", bytes.size(), " bytes cannot hold the ", counts.vertices,
        " vertices and ", counts.faces, " faces the OFF header declares"));
  }
  if (ext == "off") {
    NFDT_RETURN_IF_ERROR(
        CheckOffBody(bytes, off.counts_line, off.layout, counts, path, limits));
  }
  if (ext == "ply")
    NFDT_RETURN_IF_ERROR(CheckPlyBody(bytes, ply, path, limits));
  return counts;
}

}  // namespace nfdt::io_internal
