-- wrk script: PATCH a light with a body alternating {"on":false} and {"on":true}.
-- Each wrk thread alternates on its own, so with several connections some PATCHes find the
-- light already so (no-ops); benches/load/load.sh reads the server's metrics to say how many.
local count = 0

request = function()
  count = count + 1
  local body = (count % 2 == 1) and '{"on":false}' or '{"on":true}'
  return wrk.format("PATCH", nil, { ["Content-Type"] = "application/json" }, body)
end
