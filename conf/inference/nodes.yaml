# Query with the test nodes' own features (images for features=images), rooms from the trained graph
query: nodes
rooms: graph  # or "alone": room nodes passed through the network with self edges only
