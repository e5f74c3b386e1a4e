# MLflow: the embedded sqlite store at the project root unless MLFLOW_TRACKING_URI says otherwise
uri: ${oc.env:MLFLOW_TRACKING_URI,sqlite:///mlflow.db}
experiment: clipgraphs
figures: true  # each run's confusion heatmap PNG (its counts are logged as a table either way)
