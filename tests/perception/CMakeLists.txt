racer_add_tests(unit racer::perception racer::sim)
