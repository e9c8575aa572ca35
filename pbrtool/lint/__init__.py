"""Material lint: rule registry, rules, configuration and report formats."""
