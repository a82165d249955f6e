add_executable(ct-dic
  ct-dic/main.cpp
  ct-dic/cli_common.cpp
  ct-dic/cmd_info.cpp
  ct-dic/cmd_convert.cpp
  ct-dic/cmd_phantom.cpp
  ct-dic/cmd_correlate.cpp
  ct-dic/cmd_export.cpp
  ct-dic/cmd_series.cpp
  ct-dic/cmd_simulate.cpp
  ct-dic/cmd_render.cpp
  ct-dic/cmd_grains.cpp
  ct-dic/cmd_validate.cpp
  ct-dic/cmd_explain.cpp
  ct-dic/cmd_conceal.cpp
)
target_include_directories(ct-dic PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/ct-dic)
target_link_libraries(ct-dic PRIVATE ctdic::dic ctdic::dem ctdic::phantom ctdic::measure ctdic::explain CLI11::CLI11 nlohmann_json::nlohmann_json
  tomlplusplus::tomlplusplus
  OpenMP::OpenMP_CXX ctdic_build_flags)
target_compile_definitions(ct-dic PRIVATE CTDIC_VERSION="${PROJECT_VERSION}")
