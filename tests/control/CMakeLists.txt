racer_add_tests(unit racer::control racer::sim)
