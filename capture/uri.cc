#include "capture/uri.h"

#include <charconv>
#include <cmath>
#include <system_error>

namespace viewsphere {

namespace {

Status Invalid(std::string message) { return Status(StatusCode::kInvalidArgument, std::move(message)); }

std::string Quoted(std::string_view text) { return "'" + std::string(text) + "'"; }

// The number text without an optional leading '+' ("+-1" stays refused).
std::string_view WithoutPlus(std::string_view text) {
  if (text.size() > 1 && text[0] == '+' && text[1] != '-' && text[1] != '+') text.remove_prefix(1);
  return text;
}

}  // namespace

std::string UriLocation::uri() const { return scheme.empty() ? location : scheme + ":" + location; }

const std::string* UriLocation::Find(std::string_view key) const {
  for (const UriParam& p : params)
    if (p.key == key) return &p.value;
  return nullptr;
}

Status UriLocation::RejectUnknownKeys(std::initializer_list<std::string_view> known) const {
  for (const UriParam& p : params) {
    bool found = false;
    for (std::string_view k : known) found = found || p.key == k;
    if (found) continue;
    std::string list;
    for (std::string_view k : known) list += (list.empty() ? "" : ", ") + std::string(k);
    return Invalid("unknown option " + Quoted(p.key) + " in " + Quoted(uri()) + "; known: " +
                   (list.empty() ? std::string("none (this backend takes no options)") : list));
  }
  return Status::Ok();
}

StatusOr<UriLocation> ParseUriLocation(std::string_view scheme, std::string_view location) {
  UriLocation out;
  out.scheme = std::string(scheme);
  out.location = std::string(location);
  const size_t question = location.find('?');
  out.path = std::string(location.substr(0, question));
  if (question == std::string_view::npos) return out;
  const std::string_view query = location.substr(question + 1);
  const std::string usage = "; write ?key=value&key=value";
  if (query.empty())
    return Invalid(Quoted(out.uri()) + " has nothing after '?'" + usage + " or drop the '?'");
  size_t begin = 0;
  int index = 0;
  while (true) {
    ++index;
    size_t end = query.find('&', begin);
    if (end == std::string_view::npos) end = query.size();
    const std::string_view item = query.substr(begin, end - begin);
    if (item.empty())
      return Invalid(Quoted(out.uri()) + " has an empty parameter (number " + std::to_string(index) +
                     " of its query: a '&' at the start or end, or two in a row)" + usage);
    const size_t equals = item.find('=');
    if (equals == std::string_view::npos)
      return Invalid("parameter " + Quoted(item) + " in " + Quoted(out.uri()) + " has no '=' (it must be key=value)" +
                     "; write e.g. " + std::string(item) + "=<value>");
    if (equals == 0)
      return Invalid("parameter " + Quoted(item) + " in " + Quoted(out.uri()) + " has an empty key" + usage);
    UriParam param{std::string(item.substr(0, equals)), std::string(item.substr(equals + 1))};
    if (out.Find(param.key))
      return Invalid("parameter " + Quoted(param.key) + " is given twice in " + Quoted(out.uri()) + "; keep one");
    out.params.push_back(std::move(param));
    if (end == query.size()) break;
    begin = end + 1;
  }
  return out;
}

std::string FormatUri(std::string_view scheme, std::string_view path, const std::vector<UriParam>& params) {
  VS_CHECK_MSG(path.find('?') == std::string_view::npos, "URI path holds '?': " + std::string(path));
  std::string uri = std::string(scheme) + ":" + std::string(path);
  for (size_t i = 0; i < params.size(); ++i) {
    const UriParam& p = params[i];
    VS_CHECK_MSG(!p.key.empty() && p.key.find_first_of("=&") == std::string::npos, "bad URI key '" + p.key + "'");
    VS_CHECK_MSG(p.value.find('&') == std::string::npos, "URI value of " + p.key + " holds '&': " + p.value);
    for (size_t j = 0; j < i; ++j) VS_CHECK_MSG(params[j].key != p.key, "URI key given twice: " + p.key);
    uri += (i == 0 ? "?" : "&") + p.key + "=" + p.value;
  }
  return uri;
}

StatusOr<int64_t> ParseUriInt(const UriLocation& uri, const UriParam& param, int64_t min, int64_t max) {
  const std::string_view text = WithoutPlus(param.value);
  int64_t value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  const std::string what = param.key + "=" + param.value + " in " + Quoted(uri.uri());
  if (text.empty() || end != text.data() + text.size() || (ec != std::errc() && ec != std::errc::result_out_of_range))
    return Invalid(what + " is not an integer");
  if (ec == std::errc::result_out_of_range || value < min || value > max)
    return Invalid(what + " is outside " + std::to_string(min) + ".." + std::to_string(max));
  return value;
}

StatusOr<double> ParseUriDouble(const UriLocation& uri, const UriParam& param) {
  const std::string_view text = WithoutPlus(param.value);
  double value = 0.0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || ec != std::errc() || end != text.data() + text.size() || !std::isfinite(value))
    return Invalid(param.key + "=" + param.value + " in " + Quoted(uri.uri()) + " is not a number");
  return value;
}

}  // namespace viewsphere
