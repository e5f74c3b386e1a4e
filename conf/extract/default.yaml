store: null
