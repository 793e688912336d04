"""`atcrf report`: the paper's tables and figures from a workspace catalog.

- reports.catalog_data: reading rows from the catalog, and what data the results come from.
- reports.paper_values: the published figures (ATCRF Tables 1-3, abstract, robot experiment; KGS;
  S-RNN), transcribed as data, each with its paper, table and row and the row of ours beside it.
- reports.comparison: the pieces of a table of ours beside the papers' (cells, footnotes).
- reports.table1: Table 1 (detection) in Markdown, ours beside the paper's.
- reports.segmentation_table: segmentation quality of Table 1's rows without ground truth.
- reports.table2: Table 2 (anticipation) at each horizon, ours beside the paper's.
- reports.next_segment_table: next-segment anticipation beside S-RNN.
- reports.anticipation_figures: Fig. 11 (against horizon) and Fig. 12 (against observed time) as PNG.
- reports.confusion: confusion matrices as PNG (the paper's Fig. 8).
- reports.timeline: per-session label strips along the frames as PNG (the paper's Fig. 9).
- reports.report: report.md with its figures, written into the workspace atomically.
"""
