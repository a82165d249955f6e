#include "dic/vtk_io.hpp"

#include <cstdint>
#include <cstring>
#include <fstream>
#include <functional>
#include <sstream>
#include <vector>

#include "detail/io_common.hpp"

namespace dic {
namespace {

// One point-data array: its XML attributes and its values, filled point by point.
struct Array {
  std::string name;
  std::string type;  // Float32, Int32, UInt8
  int components = 1;
  std::function<void(std::size_t point, std::vector<char>* out)> append;
};

template <typename T>
void Put(std::vector<char>* out, T value) {
  const std::size_t at = out->size();
  out->resize(at + sizeof(T));
  std::memcpy(out->data() + at, &value, sizeof(T));
}

void PutFloats(std::vector<char>* out, const double* values, int count) {
  for (int i = 0; i < count; ++i) Put(out, static_cast<float>(values[i]));
}

// Symmetric tensor (xx, yy, zz, xy, xz, yz) as 9 row-major components.
void PutTensor(std::vector<char>* out, const std::array<double, 6>& t) {
  const double full[9] = {t[0], t[3], t[4], t[3], t[1], t[5], t[4], t[5], t[2]};
  PutFloats(out, full, 9);
}

}  // namespace

void WriteFieldVti(const DisplacementField& field, const StrainField* strain, const std::array<double, 3>& spacing_mm,
                   const std::string& path) {
  const std::size_t n = field.points.size();
  if (strain && strain->points.size() != n) throw VolumeIoError(path, "strain and displacement grids differ");
  std::vector<Array> arrays;
  arrays.push_back({"displacement_mm", "Float32", 3, [&](std::size_t p, std::vector<char>* out) {
                      const auto& u = field.points[p].displacement;
                      const double mm[3] = {u[0] * spacing_mm[0], u[1] * spacing_mm[1], u[2] * spacing_mm[2]};
                      PutFloats(out, mm, 3);
                    }});
  arrays.push_back({"displacement_voxels", "Float32", 3, [&](std::size_t p, std::vector<char>* out) {
                      PutFloats(out, field.points[p].displacement.data(), 3);
                    }});
  arrays.push_back({"zncc", "Float32", 1, [&](std::size_t p, std::vector<char>* out) {
                      PutFloats(out, &field.points[p].zncc, 1);
                    }});
  arrays.push_back({"sigma_u", "Float32", 1, [&](std::size_t p, std::vector<char>* out) {
                      PutFloats(out, &field.points[p].predicted_error, 1);
                    }});
  arrays.push_back({"status", "Int32", 1, [&](std::size_t p, std::vector<char>* out) {
                      Put(out, static_cast<int32_t>(field.points[p].status));
                    }});
  if (strain) {
    const auto& s = strain->points;
    arrays.push_back({"strain", "Float32", 9, [&](std::size_t p, std::vector<char>* out) { PutTensor(out, s[p].small); }});
    arrays.push_back(
        {"green_lagrange", "Float32", 9, [&](std::size_t p, std::vector<char>* out) { PutTensor(out, s[p].green); }});
    arrays.push_back({"volumetric", "Float32", 1, [&](std::size_t p, std::vector<char>* out) {
                        PutFloats(out, &s[p].volumetric, 1);
                      }});
    arrays.push_back({"max_shear", "Float32", 1, [&](std::size_t p, std::vector<char>* out) {
                        PutFloats(out, &s[p].max_shear, 1);
                      }});
    arrays.push_back({"gamma_xz", "Float32", 1, [&](std::size_t p, std::vector<char>* out) {
                        PutFloats(out, &s[p].gamma_xz, 1);
                      }});
    arrays.push_back({"principal", "Float32", 3, [&](std::size_t p, std::vector<char>* out) {
                        PutFloats(out, s[p].principal.data(), 3);
                      }});
    arrays.push_back({"strain_valid", "UInt8", 1, [&](std::size_t p, std::vector<char>* out) {
                        Put(out, static_cast<uint8_t>(s[p].valid ? 1 : 0));
                      }});
  }

  // The binary blocks first, to know their offsets.
  std::vector<std::vector<char>> blocks;
  for (const Array& a : arrays) {
    std::vector<char> data;
    for (std::size_t p = 0; p < n; ++p) a.append(p, &data);
    std::vector<char> block;
    Put(&block, static_cast<uint64_t>(data.size()));
    block.insert(block.end(), data.begin(), data.end());
    blocks.push_back(std::move(block));
  }
  std::ostringstream xml;
  xml.precision(10);
  const auto extent = [&field] {
    std::ostringstream e;
    e << "0 " << field.grid[0] - 1 << " 0 " << field.grid[1] - 1 << " 0 " << field.grid[2] - 1;
    return e.str();
  }();
  xml << "<?xml version=\"1.0\"?>\n"
      << "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n"
      << "  <ImageData WholeExtent=\"" << extent << "\" Origin=\"" << field.origin[0] * spacing_mm[0] << " "
      << field.origin[1] * spacing_mm[1] << " " << field.origin[2] * spacing_mm[2] << "\" Spacing=\""
      << field.step * spacing_mm[0] << " " << field.step * spacing_mm[1] << " " << field.step * spacing_mm[2]
      << "\">\n"
      << "    <FieldData>\n      <DataArray type=\"String\" Name=\"status_names\" NumberOfTuples=\""
      << kPointStatusCount << "\" format=\"ascii\">\n        ";
  // Status names as NUL-terminated strings, written as byte values.
  for (int k = 0; k < kPointStatusCount; ++k) {
    for (const char* c = ToString(static_cast<PointStatus>(k)); *c; ++c) xml << static_cast<int>(*c) << " ";
    xml << "0 ";
  }
  xml << "\n      </DataArray>\n    </FieldData>\n"
      << "    <Piece Extent=\"" << extent << "\">\n"
      << "      <PointData Vectors=\"displacement_mm\" Scalars=\"zncc\"" << (strain ? " Tensors=\"strain\"" : "") << ">\n";
  uint64_t offset = 0;
  for (std::size_t a = 0; a < arrays.size(); ++a) {
    xml << "        <DataArray type=\"" << arrays[a].type << "\" Name=\"" << arrays[a].name << "\" NumberOfComponents=\""
        << arrays[a].components << "\" format=\"appended\" offset=\"" << offset << "\"/>\n";
    offset += blocks[a].size();
  }
  xml << "      </PointData>\n      <CellData/>\n    </Piece>\n  </ImageData>\n"
      << "  <AppendedData encoding=\"raw\">\n   _";

  detail::AtomicOutput output(path);
  {
    std::ofstream out(output.temp_path(), std::ios::binary);
    if (!out) throw VolumeIoError(path, "cannot create the file");
    const std::string head = xml.str();
    out.write(head.data(), static_cast<std::streamsize>(head.size()));
    for (const auto& b : blocks) out.write(b.data(), static_cast<std::streamsize>(b.size()));
    out << "\n  </AppendedData>\n</VTKFile>\n";
    out.flush();
    if (!out) throw VolumeIoError(path, "writing failed (disk full?)");
  }
  output.Commit();
}

}  // namespace dic
