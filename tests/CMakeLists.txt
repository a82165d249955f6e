find_package(GTest REQUIRED)
include(GoogleTest)

add_library(ctdic_test_support STATIC support/test_support.cpp support/foreign_scenes.cpp)
target_include_directories(ctdic_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(ctdic_test_support PUBLIC ctdic::dic TIFF::TIFF ctdic_build_flags PRIVATE OpenMP::OpenMP_CXX)
target_compile_definitions(ctdic_test_support PUBLIC
  CTDIC_BINARY="$<TARGET_FILE:ct-dic>"
  CTDIC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  CTDIC_REAL_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/real")

# libdic's tests, which build without the DEM and the measurements: the phantom is all they take of libdem.
add_executable(ctdic_dic_tests
  test_natural_sort.cpp
  test_volume.cpp
  test_tiff_io.cpp
  test_itk_io.cpp
  test_bad_input.cpp
  test_tiff_mutation.cpp
  test_phantom.cpp
  test_correlation.cpp
  test_bspline.cpp
  test_strain.cpp
  test_vtk_io.cpp
  test_section_maps.cpp
  test_field_io.cpp
  test_field_comparison.cpp
  test_box_motion.cpp
  test_simd.cpp
  test_png_io.cpp
  test_figure.cpp
)
target_link_libraries(ctdic_dic_tests PRIVATE ctdic_test_support ctdic_dic_internal ctdic::phantom
  GTest::gtest_main OpenMP::OpenMP_CXX TIFF::TIFF Eigen3::Eigen opencv_core
  nlohmann_json::nlohmann_json ctdic_build_flags)
add_dependencies(ctdic_dic_tests ct-dic)

add_executable(ctdic_tests
  test_real_data.cpp
  test_cli.cpp
  test_render.cpp
  test_physics.cpp
  test_observables.cpp
  test_explain.cpp
  test_explain_golden.cpp
  test_explain_interval.cpp
  test_explain_figures.cpp
  test_conceal.cpp
  test_grains.cpp
  test_bundled_data.cpp
  test_bundled_configs.cpp
  test_cli_correlate.cpp
  test_cli_series.cpp
  test_cli_simulate.cpp
  test_cli_render.cpp
  test_cli_explain.cpp
  test_cli_mpi.cpp
  test_cluster.cpp
  test_dem_core.cpp
  test_dem_shear.cpp
)
target_link_libraries(ctdic_tests PRIVATE ctdic_test_support ctdic_dic_internal ctdic_dem_internal ctdic::dem ctdic::phantom ctdic::measure ctdic::explain
  GTest::gtest_main OpenMP::OpenMP_CXX TIFF::TIFF Eigen3::Eigen opencv_core
  nlohmann_json::nlohmann_json ctdic_build_flags)
add_dependencies(ctdic_tests ct-dic)
# Jobs over MPI ranks, tried under the launcher where the build has MPI (else those tests skip, saying so);
# ctdic_mpi_executor is explain's executor with a stand-in for the model.
if(MPI_C_FOUND AND MPIEXEC_EXECUTABLE)
  add_executable(ctdic_mpi_executor mpi/executor_faults.cpp)
  target_link_libraries(ctdic_mpi_executor PRIVATE ctdic_dem_internal ctdic::explain ctdic_build_flags)
  add_dependencies(ctdic_tests ctdic_mpi_executor)
  target_compile_definitions(ctdic_tests PRIVATE CTDIC_MPIEXEC="${MPIEXEC_EXECUTABLE}"
    CTDIC_MPI_EXECUTOR="$<TARGET_FILE:ctdic_mpi_executor>")
endif()
# CTest runs tests side by side (-j, one per core), each with a thread per core: OpenMP's waiting
# threads must sleep, not spin, or each test takes the cores from the other and both run several times
# slower.
set(ctdic_test_environment "OMP_WAIT_POLICY=PASSIVE")
if(CTDIC_SANITIZE)
  list(APPEND ctdic_test_environment
    "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/sanitizer/lsan.supp" "UBSAN_OPTIONS=print_stacktrace=1")
endif()
# Labels: `e2e` runs the ct-dic command or whole simulations on bundled and real data; `unit` is the
# rest (ctest -L unit, about two minutes on two cores).
set(ctdic_e2e_suites "CtDic*:DataSynthetic/*:RealData.*:BundledData.*")
gtest_discover_tests(ctdic_dic_tests DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 900 LABELS unit ENVIRONMENT "${ctdic_test_environment}")
gtest_discover_tests(ctdic_tests TEST_FILTER "-${ctdic_e2e_suites}" DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 900 LABELS unit ENVIRONMENT "${ctdic_test_environment}")
gtest_discover_tests(ctdic_tests TEST_FILTER "${ctdic_e2e_suites}" DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 900 LABELS e2e ENVIRONMENT "${ctdic_test_environment}")

if(CTDIC_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# The installed package: a program outside the tree built against it (the build's libraries and headers).
add_test(NAME Install.BuildsAProgramAgainstTheInstalledPackage
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install-check -P ${CMAKE_CURRENT_SOURCE_DIR}/install/check.cmake)
set_tests_properties(Install.BuildsAProgramAgainstTheInstalledPackage PROPERTIES LABELS e2e TIMEOUT 600)

# The validation page's generator and the docs' links; their checks run where Python is installed.
find_package(Python3 COMPONENTS Interpreter QUIET)
if(Python3_Interpreter_FOUND)
  add_test(NAME Validation.GeneratorReadsCurvesAndFindings
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/validation/test_generate.py)
  add_test(NAME Docs.LinksResolve COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/docs/test_links.py)
  set_tests_properties(Validation.GeneratorReadsCurvesAndFindings Docs.LinksResolve
    PROPERTIES LABELS unit TIMEOUT 120)
endif()
