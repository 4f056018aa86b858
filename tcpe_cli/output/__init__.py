"""Writers: Parquet time series, Table-1 reports, figures. Every file is written atomically."""
