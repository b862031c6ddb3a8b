racer_add_tests(runtime racer::runtime racer::harness)
