"""The monitoring service (`kinetrack serve`): devices upload raw chunks through a gateway, every
patient is analysed live by a streaming session, alerts reach clinicians over WebSocket and
webhooks. Storage sits behind `serve.storage.Storage`; the ingest → analysis hand-off behind
`serve.bus.Bus`. The HTTP/WebSocket API is summarised in API.md next to this file."""
