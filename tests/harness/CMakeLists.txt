# Unit tests of the simulation harness (the closed loop itself is in tests/integration).
racer_add_tests(harness racer::harness racer::io)
