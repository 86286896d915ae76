"""Studies: design, parallel execution (local processes or Ray), statistics, figures, report."""
