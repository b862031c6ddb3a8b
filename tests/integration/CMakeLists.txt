# Closed-loop tests on simulated time (label "integration", apart from the unit tests).
racer_add_tests(integration racer::apps)
