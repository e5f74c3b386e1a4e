# GPT-3 room rankings released with CLIPGraphs (Table V); covers 110 objects
name: gpt3
source:
  _target_: cg.evaluate.baselines.GptRankingScores
