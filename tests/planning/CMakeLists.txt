racer_add_tests(unit racer::planning)
if(RACER_AVX2)
  # The planner built for AVX2: the scalar flatness map's Eigen reductions change order.
  target_compile_definitions(flatness_batch_test PRIVATE RACER_AVX2=1)
endif()
