#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include "sf-igtl-server.h"

#if HAVE_IGTL

#include <netinet/in.h>
#include <netinet/tcp.h>

#include <gst/gst.h>

GST_DEBUG_CATEGORY_STATIC(sf_igtl_server_debug);
#define GST_CAT_DEFAULT sf_igtl_server_debug

namespace sf {

bool IgtlPoseServer::start(int port, std::string *err) {
  stop();
  static gsize cat_once = 0;
  if (g_once_init_enter(&cat_once)) {
    GST_DEBUG_CATEGORY_INIT(sf_igtl_server_debug, "sfigtlserver", 0,
                            "stiffflop OpenIGTLink side-stream server");
    g_once_init_leave(&cat_once, 1);
  }
  GError *e = nullptr;
  listener_ = g_socket_new(G_SOCKET_FAMILY_IPV4, G_SOCKET_TYPE_STREAM, G_SOCKET_PROTOCOL_TCP, &e);
  if (listener_) {
    GInetAddress *lo = g_inet_address_new_loopback(G_SOCKET_FAMILY_IPV4);
    GSocketAddress *sa = g_inet_socket_address_new(lo, (guint16)port);
    g_object_unref(lo);
    /* SO_REUSEADDR only lets us rebind a port in TIME_WAIT; a listening port stays taken. */
    if (!g_socket_bind(listener_, sa, TRUE, &e) || !g_socket_listen(listener_, &e))
      g_clear_object(&listener_);
    g_object_unref(sa);
  }
  if (!listener_) {
    *err = "cannot listen on 127.0.0.1:" + std::to_string(port) + ": " + (e ? e->message : "?");
    g_clear_error(&e);
    return false;
  }
  if (GSocketAddress *local = g_socket_get_local_address(listener_, nullptr)) {
    port_ = g_inet_socket_address_get_port(G_INET_SOCKET_ADDRESS(local));
    g_object_unref(local);
  }
  cancel_ = g_cancellable_new();
  thread_ = std::thread([this] { acceptLoop(); });
  GST_INFO("OpenIGTLink server listening on 127.0.0.1:%d", port_);
  return true;
}

void IgtlPoseServer::stop() {
  if (cancel_)
    g_cancellable_cancel(cancel_);
  if (thread_.joinable())
    thread_.join();
  std::lock_guard<std::mutex> lk(mu_);
  for (Client &c : clients_) {
    g_socket_close(c.socket, nullptr);
    g_object_unref(c.socket);
  }
  clients_.clear();
  stats_.clients = 0;
  if (listener_)
    g_socket_close(listener_, nullptr);
  g_clear_object(&listener_);
  g_clear_object(&cancel_);
  port_ = -1;
}

void IgtlPoseServer::acceptLoop() {
  while (!g_cancellable_is_cancelled(cancel_)) {
    GError *e = nullptr;
    GSocket *s = g_socket_accept(listener_, cancel_, &e);
    if (!s) {
      if (!g_cancellable_is_cancelled(cancel_))
        GST_WARNING("accept failed: %s", e ? e->message : "?");
      g_clear_error(&e);
      continue;
    }
    /* Sends happen on the streaming thread and must never wait for a slow client. */
    g_socket_set_blocking(s, FALSE);
    g_socket_set_option(s, IPPROTO_TCP, TCP_NODELAY, 1, nullptr);
    std::lock_guard<std::mutex> lk(mu_);
    Client c;
    c.socket = s;
    clients_.push_back(std::move(c));
    stats_.accepted++;
    stats_.clients = (guint)clients_.size();
    GST_DEBUG("client %u connected (%u now)", (guint)stats_.accepted, stats_.clients);
  }
}

bool IgtlPoseServer::flush(Client &c, std::string *why) {
  while (c.pending_off < c.pending.size()) {
    GError *e = nullptr;
    const gssize n = g_socket_send(c.socket, c.pending.data() + c.pending_off,
                                   c.pending.size() - c.pending_off, nullptr, &e);
    if (n < 0) {
      const bool would_block = g_error_matches(e, G_IO_ERROR, G_IO_ERROR_WOULD_BLOCK);
      if (!would_block)
        *why = e->message;
      g_error_free(e);
      return would_block;
    }
    c.pending_off += (size_t)n;
  }
  c.pending.clear();
  c.pending_off = 0;
  return true;
}

guint IgtlPoseServer::send(const std::vector<IgtlTransform> &transforms) {
  /* Pack once for all clients (igtl objects are small; a frame has a handful of them). */
  batch_.clear();
  /* A fresh message per transform: a reused igtl::TransformMessage re-packed after InitPack()
   * keeps a stale body size and fails the receiver's CRC check. */
  if (ts_.IsNull())
    ts_ = igtl::TimeStamp::New();
  igtl::TimeStamp::Pointer &ts = ts_;
  for (const IgtlTransform &t : transforms) {
    igtl::Matrix4x4 m;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j)
        m[i][j] = (float)t.matrix[4 * i + j];
    igtl::TransformMessage::Pointer msg = igtl::TransformMessage::New();
    msg->SetDeviceName(t.device.c_str());
    msg->SetMatrix(m);
    ts->SetTime(t.unix_time);
    msg->SetTimeStamp(ts);
    msg->Pack();
    const char *p = (const char *)msg->GetPackPointer();
    batch_.insert(batch_.end(), p, p + msg->GetPackSize());
  }
  guint dropped = 0;
  std::lock_guard<std::mutex> lk(mu_);
  for (size_t i = 0; i < clients_.size();) {
    Client &c = clients_[i];
    std::string why;
    bool alive = flush(c, &why);
    if (alive && c.pending.empty()) {
      c.pending.assign(batch_.begin(), batch_.end());
      c.pending_off = 0;
      alive = flush(c, &why);
      stats_.frames_sent++;
    } else if (alive) {
      /* still busy with an older batch: drop this frame whole, framing stays intact */
      GST_DEBUG("client %zu is not reading: frame dropped (%zu bytes still queued)", i,
                c.pending.size() - c.pending_off);
      stats_.frames_dropped++;
      dropped++;
    }
    if (!alive) {
      GST_DEBUG("client %zu removed: %s", i, why.c_str());
      g_socket_close(c.socket, nullptr);
      g_object_unref(c.socket);
      clients_.erase(clients_.begin() + (long)i);
      stats_.disconnects++;
      stats_.clients = (guint)clients_.size();
      continue;
    }
    ++i;
  }
  return dropped;
}

IgtlServerStats IgtlPoseServer::stats() const {
  std::lock_guard<std::mutex> lk(mu_);
  return stats_;
}

} // namespace sf

#endif
