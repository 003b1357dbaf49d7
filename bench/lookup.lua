-- wrk: POST /v1/lookup with the body of bench/lookup.json and the key of $SWOOP_KEY.
wrk.method = "POST"
wrk.headers["Content-Type"] = "application/json"
wrk.headers["Authorization"] = "Bearer " .. os.getenv("SWOOP_KEY")
local f = assert(io.open(os.getenv("LOOKUP_BODY"), "r"))
wrk.body = f:read("*a")
f:close()
-- Statuses are counted by the server (/metrics), across all of wrk's threads.

done = function(summary, latency, requests)
  io.write(string.format("latency_ms p50 %.2f p99 %.2f max %.2f\n",
    latency:percentile(50) / 1000, latency:percentile(99) / 1000, latency.max / 1000))
  io.write(string.format("requests %d, socket errors: connect %d read %d write %d timeout %d\n",
    summary.requests, summary.errors.connect, summary.errors.read, summary.errors.write, summary.errors.timeout))
end
