// Camera URIs: "scheme:location", the location being a path and an optional
// query of parameters. SourceRegistry splits off the scheme (at the first
// ':'); every backend reads its location with ParseUriLocation, so one rule
// set holds for all of them:
//
//   location = path [ "?" query ]        split at the FIRST '?'
//   query    = item *( "&" item )        split at every '&'
//   item     = key "=" value             split at the item's FIRST '='
//
//   - the path is everything before the first '?' (it may hold ':', '&' and
//     '='); whether it may be empty is the backend's rule;
//   - a key is not empty; a value may be empty ("manifest=") and may hold '='
//     and '?' (but not '&');
//   - nothing is decoded or trimmed (no %xx, no '+' for space); keys are
//     case-sensitive;
//   - kInvalidArgument, naming the whole URI and what is wrong, for: a '?'
//     with nothing after it ("a?"), an empty item ("a?x=1&", "a?&x=1",
//     "a?x=1&&y=2"), an item without '=' ("a?x"), an empty key ("a?=1") and a
//     key given twice ("a?x=1&x=2").
//
// Which keys exist and how their values read is each backend's: it refuses
// keys it does not know with RejectUnknownKeys (the message lists the known
// ones) and may read numbers with ParseUriInt / ParseUriDouble.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "capture/status.h"

namespace viewsphere {

struct UriParam {
  std::string key;
  std::string value;
  bool operator==(const UriParam&) const = default;
};

struct UriLocation {
  std::string scheme;             // "folder" (only for messages; may be empty)
  std::string path;               // before the first '?'
  std::vector<UriParam> params;   // in the order of the URI, keys distinct
  std::string location;           // as given: "/data/walk?fps=5"

  // The whole URI for messages: "folder:/data/walk?fps=5" (the location alone
  // when there is no scheme).
  std::string uri() const;
  // The value of `key`, or nullptr.
  const std::string* Find(std::string_view key) const;
  // kInvalidArgument for the first key not in `known`:
  // "unknown option 'speed' in 'folder:/d?speed=2'; known: fps, loop".
  Status RejectUnknownKeys(std::initializer_list<std::string_view> known) const;
};

// Splits `location` (the part after "scheme:") by the rules above. `scheme`
// only names the URI in messages.
StatusOr<UriLocation> ParseUriLocation(std::string_view scheme, std::string_view location);

// "scheme:path" or "scheme:path?k=v&k=v", which ParseUriLocation reads back as
// `path` and `params`. Programming errors (VS_CHECK): a path holding '?', an
// empty key, a key holding '=' or '&', a value holding '&', a repeated key.
std::string FormatUri(std::string_view scheme, std::string_view path, const std::vector<UriParam>& params);

// A parameter's value as a decimal integer: optional '-' or '+', digits,
// nothing else (no spaces), within [min, max]. kInvalidArgument otherwise:
// "packet_size=big in 'aravis:Fake_1?packet_size=big' is not an integer".
StatusOr<int64_t> ParseUriInt(const UriLocation& uri, const UriParam& param,
                              int64_t min = std::numeric_limits<int64_t>::min(),
                              int64_t max = std::numeric_limits<int64_t>::max());
// A parameter's value as a finite number ("5", "-0.05", "2.5e3"; optional
// leading '+'; no spaces, no hex, not inf/nan; '.' whatever the locale).
// kInvalidArgument otherwise: "fps=fast in 'folder:/d?fps=fast' is not a number".
StatusOr<double> ParseUriDouble(const UriLocation& uri, const UriParam& param);

}  // namespace viewsphere
