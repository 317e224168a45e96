"""Pictures and interactive views (needs the ``viz`` extra: matplotlib, plotly)."""
