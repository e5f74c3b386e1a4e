# Table IV: query with the objects' text embeddings (the network may have been trained on images)
query: text
rooms: graph
