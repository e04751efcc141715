"""Stage-structured NLPs: blocks of small CasADi functions mapped over stages, their exact sparse
derivatives, numeric evaluation without the whole graph, and compiled kernels. No tasks."""

from spacetime.nlp.stage_nlp import Block, NumericNLP, StageNLP

__all__ = ["Block", "NumericNLP", "StageNLP"]
