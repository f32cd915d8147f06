"""DVC stage `queries`: start/goal pairs per grid condition -> data/queries.npz + metrics."""

from latentcgan.config import QueriesParams, load_section
from latentcgan.files import write_metrics
from latentcgan.world.queries import make_queries, save_queries

if __name__ == "__main__":
    params = load_section("queries", QueriesParams)
    queries, metrics = make_queries(params)
    save_queries("data/queries.npz", queries)
    write_metrics("metrics/queries.json", metrics, ["seconds"])
