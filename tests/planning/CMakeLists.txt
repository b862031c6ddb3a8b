racer_add_tests(unit racer::planning)
