# libdem is three libraries, each depending only on those before it:
#   ctdic::dem      the DEM engine: clumps, contacts, physics modules, the shear test, configs, states;
#   ctdic::measure  synthetic scans and measurements: rendering, ground truth, grains, observables,
#                   and the folders ct-dic's jobs read and write (experiment files, simulations,
#                   rendered series, correlations and their exports, plots), without the command line;
#   ctdic::explain  the explain loop (src/explain), and explain as a job over folders: the recording
#                   checked, the model measured with a cache, the report (src/explain_job); conceal.
# ctdic::phantom, the DVC manufactured solution (textured grains moved by a known field), needs
# neither the DEM nor the measurements: libdic's tests use it with libdic alone.

add_library(ctdic_dem
  src/clump.cpp
  src/physics.cpp
  src/world.cpp
  src/world_contacts.cpp
  src/config.cpp
  src/shear_test.cpp
  src/state_io.cpp
)
ctdic_library(ctdic_dem dem)
target_include_directories(ctdic_dem
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(ctdic_dem
  PRIVATE OpenMP::OpenMP_CXX tomlplusplus::tomlplusplus Eigen3::Eigen)

add_library(ctdic_phantom src/phantom.cpp)
ctdic_library(ctdic_phantom phantom)
target_include_directories(ctdic_phantom
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(ctdic_phantom PUBLIC ctdic::dic PRIVATE OpenMP::OpenMP_CXX)

add_library(ctdic_measure
  src/render.cpp
  src/ground_truth.cpp
  src/observables.cpp
  src/grains.cpp
  src/workflow/cluster.cpp
  src/workflow/correlate_pair.cpp
  src/workflow/experiment.cpp
  src/workflow/exports.cpp
  src/workflow/files.cpp
  src/workflow/plots.cpp
  src/workflow/render_series.cpp
  src/workflow/simulate_run.cpp
)
ctdic_library(ctdic_measure measure)
target_include_directories(ctdic_measure
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(ctdic_measure
  PUBLIC ctdic::dem ctdic::dic nlohmann_json::nlohmann_json
  PRIVATE OpenMP::OpenMP_CXX tomlplusplus::tomlplusplus Eigen3::Eigen)
if(MPI_C_FOUND)
  target_link_libraries(ctdic_measure PRIVATE MPI::MPI_C)
  target_compile_definitions(ctdic_measure PRIVATE CTDIC_WITH_MPI OMPI_SKIP_MPICXX)
endif()

add_library(ctdic_explain
  src/conceal.cpp
  src/explain/attribution.cpp
  src/explain/executor.cpp
  src/explain/explain.cpp
  src/explain/fit.cpp
  src/explain/fit_estimate.cpp
  src/explain/interval.cpp
  src/explain/linear.cpp
  src/explain/misfit.cpp
  src/explain/refinement.cpp
  src/explain/report_json.cpp
  src/explain/state.cpp
  src/explain/uncertainty.cpp
  src/explain/verdict.cpp
  src/explain_job/answer.cpp
  src/explain_job/cluster_runs.cpp
  src/explain_job/figures.cpp
  src/explain_job/job.cpp
  src/explain_job/measure.cpp
  src/explain_job/model_measurement.cpp
  src/explain_job/policy.cpp
  src/explain_job/recording.cpp
  src/explain_job/report_md.cpp
)
ctdic_library(ctdic_explain explain)
target_include_directories(ctdic_explain
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(ctdic_explain
  PUBLIC ctdic::measure nlohmann_json::nlohmann_json
  PRIVATE OpenMP::OpenMP_CXX)
target_compile_definitions(ctdic_explain PRIVATE CTDIC_VERSION="${PROJECT_VERSION}")

# Internal headers (src/detail) for white-box tests.
add_library(ctdic_dem_internal INTERFACE)
target_include_directories(ctdic_dem_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(ctdic_dem_internal INTERFACE ctdic_dem)
