racer_add_tests(datasets racer::datasets)
