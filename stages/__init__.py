"""Stages of ./Allrun: one module per stage, each with run(context) -> str (see stages.allrun)."""
