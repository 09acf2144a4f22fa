#include "libcal/io/metaimage.h"

#include <zlib.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <type_traits>
#include <utility>

#include "libcal/io/atomic_file.h"

namespace calbench {

MetaImageError::MetaImageError(std::string file, std::string key, std::string detail)
    : std::runtime_error(file + ": " + (key.empty() ? "" : key + ": ") + detail),
      file_(std::move(file)),
      key_(std::move(key)),
      detail_(std::move(detail)) {}

namespace {

namespace fs = std::filesystem;

// A header is a few hundred bytes; anything longer before ElementDataFile
// is not a MetaImage header.
constexpr std::size_t kMaxHeaderBytes = 64 * 1024;

struct ElementInfo {
  MetaElementType type;
  const char* name;
  int bytes;
};
constexpr ElementInfo kElements[] = {
    {MetaElementType::kUchar, "MET_UCHAR", 1}, {MetaElementType::kChar, "MET_CHAR", 1},
    {MetaElementType::kShort, "MET_SHORT", 2}, {MetaElementType::kUshort, "MET_USHORT", 2},
    {MetaElementType::kInt, "MET_INT", 4},     {MetaElementType::kUint, "MET_UINT", 4},
    {MetaElementType::kFloat, "MET_FLOAT", 4}, {MetaElementType::kDouble, "MET_DOUBLE", 8},
};

const ElementInfo& Info(MetaElementType type) {
  for (const ElementInfo& e : kElements) {
    if (e.type == type) return e;
  }
  throw std::invalid_argument("unknown MetaElementType");
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return s;
}

std::string Trim(const std::string& s) {
  const auto begin = s.find_first_not_of(" \t\r");
  if (begin == std::string::npos) return "";
  const auto end = s.find_last_not_of(" \t\r");
  return s.substr(begin, end - begin + 1);
}

// The header: keys (lower case) to their values and the original spelling,
// and where the data starts in the file (the byte after ElementDataFile's line).
struct Header {
  std::map<std::string, std::pair<std::string, std::string>> values;  // lower key -> (key, value)
  std::size_t data_offset = 0;
  const std::string* file = nullptr;

  std::optional<std::string> Find(const std::string& key) const {
    const auto it = values.find(Lower(key));
    if (it == values.end()) return std::nullopt;
    return it->second.second;
  }
  std::string Require(const std::string& key) const {
    const std::optional<std::string> v = Find(key);
    if (!v) throw MetaImageError(*file, key, "missing (a MetaImage header needs it)");
    return *v;
  }
  // The first present of several synonyms (MetaIO accepts them all).
  std::optional<std::pair<std::string, std::string>> FindAny(std::initializer_list<const char*> keys) const {
    for (const char* key : keys) {
      const auto it = values.find(Lower(key));
      if (it != values.end()) return it->second;
    }
    return std::nullopt;
  }
};

Header ParseHeader(const std::string& text, const std::string& file) {
  Header header;
  header.file = &file;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) {
      throw MetaImageError(file, "ElementDataFile",
                           text.size() >= kMaxHeaderBytes
                               ? "not found in the first " + std::to_string(kMaxHeaderBytes) + " bytes: not a MetaImage file"
                               : "missing: the header ends without it (truncated or not a MetaImage file)");
    }
    const std::string line = text.substr(pos, eol - pos);
    pos = eol + 1;
    if (Trim(line).empty()) continue;
    const std::size_t eq = line.find('=');
    if (eq == std::string::npos) {
      throw MetaImageError(file, "", "header line \"" + Trim(line).substr(0, 80) +
                                         "\" is not \"Key = value\" (not a MetaImage file, or binary data before ElementDataFile)");
    }
    const std::string key = Trim(line.substr(0, eq));
    const std::string value = Trim(line.substr(eq + 1));
    header.values[Lower(key)] = {key, value};
    if (Lower(key) == "elementdatafile") {
      header.data_offset = pos;
      return header;
    }
  }
  throw MetaImageError(file, "ElementDataFile", "missing: the header ends without it (truncated or not a MetaImage file)");
}

std::vector<double> Numbers(const std::string& file, const std::string& key, const std::string& value) {
  std::vector<double> numbers;
  std::istringstream in(value);
  std::string token;
  while (in >> token) {
    double x = 0;
    const char* end = token.data() + token.size();
    const auto [ptr, ec] = std::from_chars(token.data(), end, x);
    if (ec != std::errc() || ptr != end || !std::isfinite(x)) {
      throw MetaImageError(file, key, "\"" + token.substr(0, 40) + "\" is not a finite number");
    }
    numbers.push_back(x);
  }
  return numbers;
}

std::vector<double> NumbersOfSize(const std::string& file, const std::string& key, const std::string& value,
                                  std::size_t n) {
  std::vector<double> numbers = Numbers(file, key, value);
  if (numbers.size() != n) {
    throw MetaImageError(file, key, "has " + std::to_string(numbers.size()) + " numbers, expected " +
                                        std::to_string(n) + " (NDims)");
  }
  return numbers;
}

bool Boolean(const std::string& file, const std::string& key, const std::string& value) {
  const std::string v = Lower(value);
  if (v == "true" || v == "1") return true;
  if (v == "false" || v == "0") return false;
  throw MetaImageError(file, key, "\"" + value.substr(0, 40) + "\" is not True or False");
}

MetaElementType ElementType(const std::string& file, const std::string& value) {
  for (const ElementInfo& e : kElements) {
    if (value == e.name) return e.type;
  }
  throw MetaImageError(file, "ElementType",
                       "\"" + value.substr(0, 40) +
                           "\" is not supported (MET_UCHAR, MET_CHAR, MET_SHORT, MET_USHORT, MET_INT, MET_UINT, "
                           "MET_FLOAT, MET_DOUBLE)");
}

// Reads `count` bytes at `offset` of a file, after checking the file holds them.
std::string ReadBytes(const std::string& path, std::uintmax_t offset, std::uintmax_t count, const std::string& what) {
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) throw MetaImageError(path, "", "cannot read " + what + ": " + ec.message());
  if (size < offset || size - offset < count) {
    throw MetaImageError(path, "", what + " is truncated: " + std::to_string(size < offset ? 0 : size - offset) +
                                       " bytes, expected " + std::to_string(count));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw MetaImageError(path, "", "cannot open " + what);
  std::string bytes(std::size_t(count), '\0');
  in.seekg(std::streamoff(offset));
  in.read(bytes.data(), std::streamsize(count));
  if (!in) throw MetaImageError(path, "", "cannot read " + what);
  return bytes;
}

// Inflates a zlib stream to exactly `expected` bytes.
std::string Inflate(const std::string& compressed, std::size_t expected, const std::string& path) {
  std::string out(expected, '\0');
  z_stream stream{};
  if (inflateInit(&stream) != Z_OK) throw MetaImageError(path, "CompressedData", "zlib failed to start");
  stream.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(compressed.data()));
  stream.next_out = reinterpret_cast<Bytef*>(out.data());
  std::size_t in_left = compressed.size();
  std::size_t out_left = expected;
  int status = Z_OK;
  // zlib counts in uInt: feed large buffers in chunks.
  constexpr std::size_t kChunk = std::size_t(1) << 30;
  while (status == Z_OK) {
    if (stream.avail_in == 0 && in_left > 0) {
      stream.avail_in = uInt(std::min(in_left, kChunk));
      in_left -= stream.avail_in;
    }
    if (stream.avail_out == 0 && out_left > 0) {
      stream.avail_out = uInt(std::min(out_left, kChunk));
      out_left -= stream.avail_out;
    }
    const uInt before_in = stream.avail_in, before_out = stream.avail_out;
    status = inflate(&stream, Z_NO_FLUSH);
    if (status == Z_BUF_ERROR || (status == Z_OK && stream.avail_in == before_in && stream.avail_out == before_out)) {
      break;
    }
  }
  const std::size_t produced = std::size_t(stream.total_out);
  inflateEnd(&stream);
  if (status != Z_STREAM_END || produced != expected) {
    throw MetaImageError(path, "CompressedData",
                         status == Z_STREAM_END || status == Z_OK || status == Z_BUF_ERROR
                             ? "the compressed data inflates to " + std::string(produced < expected ? "fewer" : "more") +
                                   " bytes than DimSize x ElementType (" + std::to_string(expected) +
                                   "): truncated or corrupt"
                             : "the compressed data is corrupt (zlib error " + std::to_string(status) + ")");
  }
  return out;
}

// Deflates `data` into one zlib stream (what ITK writes for CompressedData).
std::string Deflate(const std::string& data, const std::string& path) {
  uLongf size = compressBound(uLong(data.size()));
  std::string out(size, '\0');
  if (compress2(reinterpret_cast<Bytef*>(out.data()), &size, reinterpret_cast<const Bytef*>(data.data()),
                uLong(data.size()), Z_DEFAULT_COMPRESSION) != Z_OK)
    throw MetaImageError(path, "CompressedData", "zlib failed to compress the data");
  out.resize(size);
  return out;
}

template <typename T>
T Load(const char* p, bool swap) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (swap) std::reverse(b, b + sizeof(T));
  T value;
  std::memcpy(&value, b, sizeof(T));
  return value;
}

template <typename T>
void Convert(const std::string& bytes, bool swap, std::vector<float>& out) {
  const char* p = bytes.data();
  for (float& v : out) {
    v = float(Load<T>(p, swap));
    p += sizeof(T);
  }
}

std::vector<float> Decode(const std::string& bytes, MetaElementType type, std::size_t count, bool msb) {
  const bool swap = msb != (std::endian::native == std::endian::big);
  std::vector<float> out(count);
  switch (type) {
    case MetaElementType::kUchar: Convert<std::uint8_t>(bytes, false, out); break;
    case MetaElementType::kChar: Convert<std::int8_t>(bytes, false, out); break;
    case MetaElementType::kShort: Convert<std::int16_t>(bytes, swap, out); break;
    case MetaElementType::kUshort: Convert<std::uint16_t>(bytes, swap, out); break;
    case MetaElementType::kInt: Convert<std::int32_t>(bytes, swap, out); break;
    case MetaElementType::kUint: Convert<std::uint32_t>(bytes, swap, out); break;
    case MetaElementType::kFloat: Convert<float>(bytes, swap, out); break;
    case MetaElementType::kDouble: Convert<double>(bytes, swap, out); break;
  }
  return out;
}

void CheckIdentity(const Header& header, const std::string& file, int ndims) {
  const auto matrix = header.FindAny({"TransformMatrix", "Rotation", "Orientation"});
  if (!matrix) return;
  const std::vector<double> m = NumbersOfSize(file, matrix->first, matrix->second, std::size_t(ndims * ndims));
  for (int r = 0; r < ndims; ++r) {
    for (int c = 0; c < ndims; ++c) {
      if (std::abs(m[std::size_t(r * ndims + c)] - (r == c ? 1.0 : 0.0)) > 1e-6) {
        throw MetaImageError(file, matrix->first,
                             "is not the identity: calbench's volumes are axis-aligned in the image frame, so a "
                             "rotated volume would be read in the wrong place; resample it to an axis-aligned grid "
                             "(e.g. 3-D Slicer's Resample Scalar/Vector/DWI Volume) first");
      }
    }
  }
}

}  // namespace

const char* MetaElementTypeName(MetaElementType type) { return Info(type).name; }

MetaImage ReadMetaImage(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in || fs::is_directory(path)) throw MetaImageError(path, "", "cannot open the file");
  std::string head(kMaxHeaderBytes, '\0');
  in.read(head.data(), std::streamsize(head.size()));
  head.resize(std::size_t(in.gcount()));
  const Header header = ParseHeader(head, path);

  if (const auto object = header.Find("ObjectType"); object && Lower(*object) != "image") {
    throw MetaImageError(path, "ObjectType", "is \"" + object->substr(0, 40) + "\", expected Image");
  }
  MetaImage image;
  const std::vector<double> ndims = NumbersOfSize(path, "NDims", header.Require("NDims"), 1);
  if (ndims[0] != 2 && ndims[0] != 3) {
    throw MetaImageError(path, "NDims", "is " + header.Require("NDims") + ", expected 2 or 3");
  }
  image.ndims = int(ndims[0]);
  const std::size_t n = std::size_t(image.ndims);
  const std::vector<double> dims = NumbersOfSize(path, "DimSize", header.Require("DimSize"), n);
  std::size_t count = 1;
  for (std::size_t a = 0; a < n; ++a) {
    if (dims[a] < 1 || dims[a] > double(std::numeric_limits<int>::max()) || dims[a] != std::floor(dims[a])) {
      throw MetaImageError(path, "DimSize", "is " + header.Require("DimSize") + ", expected positive integers");
    }
    image.dim_size[a] = int(dims[a]);
    // Checked before multiplying further: no overflow, no huge allocation.
    if (double(count) * dims[a] > double(kMaxMetaImageVoxels)) {
      throw MetaImageError(path, "DimSize", "is " + header.Require("DimSize") + ": more than " +
                                                std::to_string(kMaxMetaImageVoxels) + " voxels (corrupt header?)");
    }
    count *= std::size_t(dims[a]);
  }
  if (const auto channels = header.Find("ElementNumberOfChannels");
      channels && NumbersOfSize(path, "ElementNumberOfChannels", *channels, 1)[0] != 1) {
    throw MetaImageError(path, "ElementNumberOfChannels", "is " + *channels + ": only single-channel images are supported");
  }
  if (const auto binary = header.Find("BinaryData"); binary && !Boolean(path, "BinaryData", *binary)) {
    throw MetaImageError(path, "BinaryData", "is False: ASCII voxel data is not supported");
  }
  image.element_type = ElementType(path, header.Require("ElementType"));
  if (const auto spacing = header.FindAny({"ElementSpacing", "ElementSize"})) {
    const std::vector<double> s = NumbersOfSize(path, spacing->first, spacing->second, n);
    for (std::size_t a = 0; a < n; ++a) {
      if (!(s[a] > 0)) throw MetaImageError(path, spacing->first, "is " + spacing->second + ", expected positive spacings");
      image.spacing[a] = s[a];
    }
  }
  if (const auto offset = header.FindAny({"Offset", "Position", "Origin"})) {
    const std::vector<double> o = NumbersOfSize(path, offset->first, offset->second, n);
    for (std::size_t a = 0; a < n; ++a) image.offset[a] = o[a];
  }
  CheckIdentity(header, path, image.ndims);
  bool msb = false;
  if (const auto order = header.FindAny({"BinaryDataByteOrderMSB", "ElementByteOrderMSB"})) {
    msb = Boolean(path, order->first, order->second);
  }
  bool compressed = false;
  if (const auto c = header.Find("CompressedData")) compressed = Boolean(path, "CompressedData", *c);

  const std::size_t data_bytes = count * std::size_t(Info(image.element_type).bytes);
  const std::string data_file = header.Require("ElementDataFile");
  std::string data_path = path;
  std::uintmax_t data_offset = header.data_offset;
  if (Lower(data_file) != "local") {
    if (std::any_of(data_file.begin(), data_file.end(), [](unsigned char c) { return c < 0x20 || c == 0x7f; })) {
      throw MetaImageError(path, "ElementDataFile", "holds control characters: not a file name (a corrupt header?)");
    }
    if (Lower(data_file) == "list" || data_file.find('%') != std::string::npos || data_file.find(' ') != std::string::npos) {
      throw MetaImageError(path, "ElementDataFile",
                           "is \"" + data_file.substr(0, 80) + "\": file lists and patterns are not supported (one raw file or LOCAL)");
    }
    const fs::path raw(data_file);
    data_path = (raw.is_absolute() ? raw : fs::path(path).parent_path() / raw).string();
    data_offset = 0;
    if (const auto skip = header.Find("HeaderSize")) {
      const double h = NumbersOfSize(path, "HeaderSize", *skip, 1)[0];
      if (h == -1 && !compressed) {
        std::error_code ec;
        const std::uintmax_t size = fs::file_size(data_path, ec);
        if (ec) throw MetaImageError(data_path, "", "cannot read the raw data file: " + ec.message());
        if (size < data_bytes) {
          throw MetaImageError(data_path, "", "the raw data is truncated: " + std::to_string(size) + " bytes, expected " +
                                                  std::to_string(data_bytes));
        }
        data_offset = size - data_bytes;
      } else if (h >= 0 && h == std::floor(h)) {
        data_offset = std::uintmax_t(h);
      } else {
        throw MetaImageError(path, "HeaderSize", "is " + *skip + ", expected a byte count or -1");
      }
    }
  }

  std::string bytes;
  if (compressed) {
    std::error_code ec;
    const std::uintmax_t size = fs::file_size(data_path, ec);
    if (ec) throw MetaImageError(data_path, "", "cannot read the data: " + ec.message());
    std::uintmax_t stored = size > data_offset ? size - data_offset : 0;
    if (const auto c = header.Find("CompressedDataSize")) {
      const double claimed = NumbersOfSize(path, "CompressedDataSize", *c, 1)[0];
      if (claimed < 0 || claimed > double(stored)) {
        throw MetaImageError(path, "CompressedDataSize", "is " + *c + " but the file holds " + std::to_string(stored) +
                                                             " bytes of data (truncated)");
      }
      stored = std::uintmax_t(claimed);
    }
    // zlib compresses at most ~1000:1; a larger claim is a corrupt header
    // (refused here so that a tiny file cannot make us allocate gigabytes).
    if (double(data_bytes) > 1032.0 * double(stored) + 64) {
      throw MetaImageError(data_path, "CompressedData", std::to_string(stored) + " compressed bytes cannot hold " +
                                                            std::to_string(data_bytes) + " bytes (truncated or corrupt)");
    }
    bytes = Inflate(ReadBytes(data_path, data_offset, stored, "the compressed data"), data_bytes, data_path);
  } else {
    bytes = ReadBytes(data_path, data_offset, data_bytes, data_path == path ? "the inline data" : "the raw data");
  }
  image.data = Decode(bytes, image.element_type, count, msb);
  return image;
}

namespace {

std::string FormatNumbers(const double* values, int n) {
  std::string out;
  for (int a = 0; a < n; ++a) {
    char buffer[32];
    const auto result = std::to_chars(buffer, buffer + sizeof(buffer), values[a]);
    if (a) out += ' ';
    out.append(buffer, result.ptr);
  }
  return out;
}

template <typename T>
void Store(const std::vector<float>& data, std::string& out) {
  out.resize(data.size() * sizeof(T));
  char* p = out.data();
  for (const float v : data) {
    T value;
    if constexpr (std::is_integral_v<T>) {
      const double r = std::isfinite(v) ? std::round(double(v)) : 0.0;
      value = T(std::clamp(r, double(std::numeric_limits<T>::min()), double(std::numeric_limits<T>::max())));
    } else {
      value = T(v);
    }
    unsigned char b[sizeof(T)];
    std::memcpy(b, &value, sizeof(T));
    if constexpr (std::endian::native == std::endian::big) std::reverse(b, b + sizeof(T));
    std::memcpy(p, b, sizeof(T));
    p += sizeof(T);
  }
}

std::string Encode(const std::vector<float>& data, MetaElementType type) {
  std::string out;
  switch (type) {
    case MetaElementType::kUchar: Store<std::uint8_t>(data, out); break;
    case MetaElementType::kChar: Store<std::int8_t>(data, out); break;
    case MetaElementType::kShort: Store<std::int16_t>(data, out); break;
    case MetaElementType::kUshort: Store<std::uint16_t>(data, out); break;
    case MetaElementType::kInt: Store<std::int32_t>(data, out); break;
    case MetaElementType::kUint: Store<std::uint32_t>(data, out); break;
    case MetaElementType::kFloat: Store<float>(data, out); break;
    case MetaElementType::kDouble: Store<double>(data, out); break;
  }
  return out;
}

}  // namespace

void WriteMetaImage(const MetaImage& image, const std::string& path, MetaElementType type,
                    const WriteOptions& options, MetaCompression compression) {
  if (image.ndims != 2 && image.ndims != 3) throw MetaImageError(path, "NDims", "must be 2 or 3");
  if (image.ndims == 2 && image.dim_size[2] != 1) throw MetaImageError(path, "DimSize", "a 2-D image has one slice");
  std::size_t count = 1;
  for (int a = 0; a < 3; ++a) {
    if (image.dim_size[a] < 1) throw MetaImageError(path, "DimSize", "sizes must be positive");
    count *= std::size_t(image.dim_size[a]);
  }
  if (count != image.data.size()) {
    throw MetaImageError(path, "DimSize", std::to_string(image.data.size()) + " values for " + std::to_string(count) +
                                              " voxels");
  }
  if (!image.spacing.allFinite() || (image.spacing.array() <= 0).any() || !image.offset.allFinite()) {
    throw MetaImageError(path, "ElementSpacing", "spacing must be finite and positive, the offset finite");
  }
  const int n = image.ndims;
  const double identity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const double identity2[4] = {1, 0, 0, 1};
  const double dims[3] = {double(image.dim_size[0]), double(image.dim_size[1]), double(image.dim_size[2])};
  const fs::path target(path);
  const bool inline_data = Lower(target.extension().string()) == ".mha";
  const fs::path raw = fs::path(target).replace_extension(".raw");
  std::string header;
  header += "ObjectType = Image\n";
  header += "NDims = " + std::to_string(n) + "\n";
  header += "BinaryData = True\n";
  header += "BinaryDataByteOrderMSB = False\n";
  const bool zlib = compression == MetaCompression::kZlib;
  header += zlib ? "CompressedData = True\n" : "CompressedData = False\n";
  header += "TransformMatrix = " + FormatNumbers(n == 3 ? identity : identity2, n * n) + "\n";
  header += "Offset = " + FormatNumbers(image.offset.data(), n) + "\n";
  header += "ElementSpacing = " + FormatNumbers(image.spacing.data(), n) + "\n";
  header += "DimSize = " + FormatNumbers(dims, n) + "\n";
  header += std::string("ElementType = ") + MetaElementTypeName(type) + "\n";
  const std::string data = zlib ? Deflate(Encode(image.data, type), path) : Encode(image.data, type);
  if (zlib) header += "CompressedDataSize = " + std::to_string(data.size()) + "\n";
  header += "ElementDataFile = " + (inline_data ? std::string("LOCAL") : raw.filename().string()) + "\n";
  if (inline_data) {
    WriteFileAtomically(target, header + data, options);
  } else {
    // The raw file first: a header never names a file that is not there.
    WriteFileAtomically(raw, data, options);
    WriteFileAtomically(target, header, options);
  }
}

}  // namespace calbench
