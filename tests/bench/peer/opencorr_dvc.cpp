// The peer of tests/bench/dvc_side_by_side.sh: OpenCorr's path-independent DVC (FFTCC3D, then
// ICGN3D1 with cubic B-splines) on a grid of points, timed as a whole process like ct-dic.
//   opencorr_dvc REFERENCE.tif DEFORMED.tif OUT.csv FIRST LAST STEP RADIUS THREADS
// Points: x, y, z each from FIRST to LAST by STEP (voxels); subsets of (2 RADIUS + 1)^3 voxels.
// OUT.csv: x,y,z,ux,uy,uz,zncc,converged.
// Build it against an OpenCorr checkout (not part of ct-dic's build); the script prints how.
#include <omp.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "oc_fftcc.h"
#include "oc_icgn.h"
#include "oc_image.h"
#include "oc_poi.h"

int main(int argc, char** argv) {
  if (argc != 9) {
    std::cerr << "usage: opencorr_dvc REFERENCE.tif DEFORMED.tif OUT.csv FIRST LAST STEP RADIUS THREADS\n";
    return 2;
  }
  const int first = std::atoi(argv[4]);
  const int last = std::atoi(argv[5]);
  const int step = std::atoi(argv[6]);
  const int radius = std::atoi(argv[7]);
  const int threads = std::atoi(argv[8]);
  omp_set_num_threads(threads);
  opencorr::Image3D reference(argv[1]);
  opencorr::Image3D deformed(argv[2]);
  std::vector<opencorr::POI3D> points;
  for (int z = first; z <= last; z += step) {
    for (int y = first; y <= last; y += step) {
      for (int x = first; x <= last; x += step) points.emplace_back(opencorr::Point3D(x, y, z));
    }
  }
  opencorr::FFTCC3D fftcc(radius, radius, radius, threads);
  fftcc.setImages(reference, deformed);
  fftcc.compute(points);
  constexpr float kConvergence = 0.001f;  // |dp| at the subset edge, as ct-dic's default
  constexpr int kMaxIterations = 50;
  opencorr::ICGN3D1 icgn(radius, radius, radius, kConvergence, kMaxIterations, threads);
  icgn.setImages(reference, deformed);
  icgn.prepare();
  icgn.compute(points);
  std::ofstream out(argv[3]);
  out << "x,y,z,ux,uy,uz,zncc,converged\n";
  for (const opencorr::POI3D& p : points) {
    // OpenCorr marks a failed point with a negative ZNCC.
    const bool converged = p.result.zncc >= 0.0f && p.result.convergence < kConvergence;
    out << p.x << ',' << p.y << ',' << p.z << ',' << p.deformation.u << ',' << p.deformation.v << ','
        << p.deformation.w << ',' << p.result.zncc << ',' << (converged ? 1 : 0) << '\n';
  }
  return out ? 0 : 1;
}
