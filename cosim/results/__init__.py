"""What a run leaves: scores and ``[expect]`` checks (:mod:`metrics`), CSV and JSON
(:mod:`files`), figures (:mod:`plots`), the printed report (:mod:`report`) and JUnit XML
(:mod:`junit`).
"""
