#include "dic/field_io.hpp"

#include <cmath>
#include <cstdio>
#include <memory>

#include "detail/io_common.hpp"

namespace dic {
namespace {

// "nan" for NaN, else a fixed number of decimals.
void Put(std::FILE* f, double v, const char* format) {
  if (std::isnan(v)) {
    std::fputs("nan", f);
  } else {
    std::fprintf(f, format, v);
  }
}

}  // namespace

void WritePointsCsv(const DisplacementField& field, const std::array<double, 3>& spacing_mm, const std::string& path) {
  detail::AtomicOutput output(path);
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(output.temp_path().c_str(), "w"), &std::fclose);
  if (!file) throw VolumeIoError(path, "cannot create the file");
  std::FILE* f = file.get();
  std::fputs("x,y,z,ux,uy,uz,zncc,iterations,status,ok,sigma_u,dudx,dudy,dudz,dvdx,dvdy,dvdz,dwdx,dwdy,dwdz,"
             "ux_mm,uy_mm,uz_mm\n", f);
  for (const PointResult& p : field.points) {
    std::fprintf(f, "%.0f,%.0f,%.0f", p.position[0], p.position[1], p.position[2]);
    for (double u : p.displacement) {
      std::fputc(',', f);
      Put(f, u, "%.6f");
    }
    std::fputc(',', f);
    Put(f, p.zncc, "%.6f");
    std::fprintf(f, ",%d,%s,%d,", p.iterations, ToString(p.status), p.status == PointStatus::kConverged ? 1 : 0);
    Put(f, p.predicted_error, "%.5f");
    for (double g : p.gradient) {
      std::fputc(',', f);
      Put(f, g, "%.7f");
    }
    for (int a = 0; a < 3; ++a) {
      std::fputc(',', f);
      Put(f, p.displacement[static_cast<std::size_t>(a)] * spacing_mm[static_cast<std::size_t>(a)], "%.7f");
    }
    std::fputc('\n', f);
  }
  if (std::fflush(f) != 0 || std::ferror(f)) throw VolumeIoError(path, "writing failed (disk full?)");
  file.reset();
  output.Commit();
}

}  // namespace dic
