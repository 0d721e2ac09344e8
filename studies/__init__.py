"""Studies built on diffveh (thesis cases, setup studies, tuning); not part of the library."""
