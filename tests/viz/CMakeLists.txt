racer_add_tests(viz racer::viz)
