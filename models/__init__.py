"""Robot descriptions and arm files (data only), installed as drake_mm.models; see drake_mm/io/resources.py."""
