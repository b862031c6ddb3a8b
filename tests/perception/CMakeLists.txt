racer_add_tests(perception racer::perception racer::sim)
