#include "capture/uri.h"

#include <gtest/gtest.h>

namespace viewsphere {
namespace {

std::vector<UriParam> Params(std::initializer_list<UriParam> params) { return params; }

TEST(UriLocationTest, SplitsPathAndOrderedParameters) {
  StatusOr<UriLocation> uri = ParseUriLocation("folder", "/data/walk?loop=1&fps=5&manifest=");
  ASSERT_TRUE(uri.ok()) << uri.status().ToString();
  EXPECT_EQ(uri->scheme, "folder");
  EXPECT_EQ(uri->path, "/data/walk");
  // In the URI's order, not sorted; an empty value is a value.
  EXPECT_EQ(uri->params, Params({{"loop", "1"}, {"fps", "5"}, {"manifest", ""}}));
  EXPECT_EQ(uri->location, "/data/walk?loop=1&fps=5&manifest=");
  EXPECT_EQ(uri->uri(), "folder:/data/walk?loop=1&fps=5&manifest=");
  ASSERT_NE(uri->Find("fps"), nullptr);
  EXPECT_EQ(*uri->Find("fps"), "5");
  EXPECT_EQ(uri->Find("speed"), nullptr);
}

TEST(UriLocationTest, ExactRules) {
  // No '?': all path, no parameters; the path may be empty and hold '&' and '='.
  StatusOr<UriLocation> plain = ParseUriLocation("aravis", "");
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(plain->path, "");
  EXPECT_TRUE(plain->params.empty());
  StatusOr<UriLocation> odd_path = ParseUriLocation("folder", "/a&b=c:d");
  ASSERT_TRUE(odd_path.ok());
  EXPECT_EQ(odd_path->path, "/a&b=c:d");
  EXPECT_TRUE(odd_path->params.empty());
  // Only an empty path before the query.
  StatusOr<UriLocation> no_path = ParseUriLocation("synthetic", "?seed=3");
  ASSERT_TRUE(no_path.ok());
  EXPECT_EQ(no_path->path, "");
  EXPECT_EQ(no_path->params, Params({{"seed", "3"}}));
  // The first '?' splits; a value may hold '=' and '?'.
  StatusOr<UriLocation> values = ParseUriLocation("x", "p?a=b=c&q=what?&e=");
  ASSERT_TRUE(values.ok()) << values.status().ToString();
  EXPECT_EQ(values->path, "p");
  EXPECT_EQ(values->params, Params({{"a", "b=c"}, {"q", "what?"}, {"e", ""}}));
  // Nothing is decoded, trimmed or folded in case.
  StatusOr<UriLocation> raw = ParseUriLocation("x", "p%20q?Key=%41+b& k= v ");
  ASSERT_TRUE(raw.ok()) << raw.status().ToString();
  EXPECT_EQ(raw->path, "p%20q");
  EXPECT_EQ(raw->params, Params({{"Key", "%41+b"}, {" k", " v "}}));
  // Keys differing in case are different keys.
  EXPECT_TRUE(ParseUriLocation("x", "p?fps=1&FPS=2").ok());
}

// Each malformed query: kInvalidArgument, the whole URI named, and what is wrong.
TEST(UriLocationTest, RefusesMalformedQueriesNamingTheUri) {
  struct Case {
    const char* location;
    const char* expected;  // the exact message
  };
  for (const Case& c : {
           Case{"/d?", "'folder:/d?' has nothing after '?'; write ?key=value&key=value or drop the '?'"},
           Case{"/d?fps=1&", "'folder:/d?fps=1&' has an empty parameter (number 2 of its query: a '&' at the start "
                             "or end, or two in a row); write ?key=value&key=value"},
           Case{"/d?&fps=1", "'folder:/d?&fps=1' has an empty parameter (number 1 of its query: a '&' at the start "
                             "or end, or two in a row); write ?key=value&key=value"},
           Case{"/d?fps=1&&loop=1", "'folder:/d?fps=1&&loop=1' has an empty parameter (number 2 of its query: a '&' "
                                    "at the start or end, or two in a row); write ?key=value&key=value"},
           Case{"/d?fps", "parameter 'fps' in 'folder:/d?fps' has no '=' (it must be key=value); write e.g. "
                          "fps=<value>"},
           Case{"/d?loop=1&fps", "parameter 'fps' in 'folder:/d?loop=1&fps' has no '=' (it must be key=value); "
                                 "write e.g. fps=<value>"},
           Case{"/d?=5", "parameter '=5' in 'folder:/d?=5' has an empty key; write ?key=value&key=value"},
           Case{"/d?fps=1&fps=2", "parameter 'fps' is given twice in 'folder:/d?fps=1&fps=2'; keep one"},
           Case{"/d?fps=1&fps=1", "parameter 'fps' is given twice in 'folder:/d?fps=1&fps=1'; keep one"},
       }) {
    StatusOr<UriLocation> uri = ParseUriLocation("folder", c.location);
    ASSERT_FALSE(uri.ok()) << c.location;
    EXPECT_EQ(uri.status().code(), StatusCode::kInvalidArgument) << c.location;
    EXPECT_EQ(uri.status().message(), c.expected) << c.location;
  }
  // Without a scheme the location alone is named.
  EXPECT_EQ(ParseUriLocation("", "/d?fps=1&fps=2").status().message(),
            "parameter 'fps' is given twice in '/d?fps=1&fps=2'; keep one");
}

TEST(UriLocationTest, UnknownKeysListTheKnownOnes) {
  StatusOr<UriLocation> uri = ParseUriLocation("aravis", "Fake_1?packet_size=8000&exposure=3");
  ASSERT_TRUE(uri.ok());
  EXPECT_TRUE(uri->RejectUnknownKeys({"packet_size", "probe_ms", "exposure"}).ok());
  Status unknown = uri->RejectUnknownKeys({"packet_size", "probe_ms"});
  EXPECT_EQ(unknown.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(unknown.message(),
            "unknown option 'exposure' in 'aravis:Fake_1?packet_size=8000&exposure=3'; known: packet_size, probe_ms");
  StatusOr<UriLocation> none = ParseUriLocation("v4l2", "/dev/video0?x=1");
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->RejectUnknownKeys({}).message(),
            "unknown option 'x' in 'v4l2:/dev/video0?x=1'; known: none (this backend takes no options)");
  StatusOr<UriLocation> empty = ParseUriLocation("v4l2", "/dev/video0");
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->RejectUnknownKeys({}).ok());
}

TEST(UriLocationTest, FormatUriIsReadBack) {
  EXPECT_EQ(FormatUri("aravis", "Fake_1", {}), "aravis:Fake_1");
  EXPECT_EQ(FormatUri("aravis", "", {}), "aravis:");
  const std::vector<UriParam> params = {{"packet_size", "8000"}, {"probe_ms", "500"}, {"note", "a=b"}};
  const std::string text = FormatUri("aravis", "127.0.0.1", params);
  EXPECT_EQ(text, "aravis:127.0.0.1?packet_size=8000&probe_ms=500&note=a=b");
  StatusOr<UriLocation> back = ParseUriLocation("aravis", text.substr(text.find(':') + 1));
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->path, "127.0.0.1");
  EXPECT_EQ(back->params, params);
  EXPECT_EQ(back->uri(), text);
}

TEST(UriLocationTest, FormatUriRefusesWhatCannotBeReadBack) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_DEATH((void)FormatUri("x", "a?b", {}), "holds '\\?'");
  EXPECT_DEATH((void)FormatUri("x", "a", {{"", "1"}}), "bad URI key");
  EXPECT_DEATH((void)FormatUri("x", "a", {{"k&j", "1"}}), "bad URI key");
  EXPECT_DEATH((void)FormatUri("x", "a", {{"k", "1&j=2"}}), "holds '&'");
  EXPECT_DEATH((void)FormatUri("x", "a", {{"k", "1"}, {"k", "2"}}), "given twice");
}

TEST(UriValueTest, ParsesIntegers) {
  StatusOr<UriLocation> uri = ParseUriLocation("aravis", "F?a=8000&b=-12&c=+7&d=big&e=&f= 5&g=5 &h=1.5&i=0x10&j=99999999999999999999&k=70000");
  ASSERT_TRUE(uri.ok()) << uri.status().ToString();
  auto param = [&](const char* key) { return UriParam{key, *uri->Find(key)}; };
  EXPECT_EQ(*ParseUriInt(*uri, param("a")), 8000);
  EXPECT_EQ(*ParseUriInt(*uri, param("b")), -12);
  EXPECT_EQ(*ParseUriInt(*uri, param("c")), 7);
  for (const char* bad : {"d", "e", "f", "g", "h", "i"}) {
    StatusOr<int64_t> value = ParseUriInt(*uri, param(bad));
    ASSERT_FALSE(value.ok()) << bad;
    EXPECT_EQ(value.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(value.status().message().find(std::string(bad) + "=" + *uri->Find(bad) + " in 'aravis:F?a=8000"),
              std::string::npos)
        << value.status().message();
    EXPECT_NE(value.status().message().find("is not an integer"), std::string::npos) << value.status().message();
  }
  EXPECT_EQ(ParseUriInt(*uri, param("d")).status().message(),
            "d=big in '" + uri->uri() + "' is not an integer");
  EXPECT_EQ(ParseUriInt(*uri, param("j")).status().message(),
            "j=99999999999999999999 in '" + uri->uri() + "' is outside -9223372036854775808..9223372036854775807");
  EXPECT_EQ(ParseUriInt(*uri, param("k"), 0, 65535).status().message(),
            "k=70000 in '" + uri->uri() + "' is outside 0..65535");
  EXPECT_EQ(*ParseUriInt(*uri, param("k"), 0, 70000), 70000);
}

TEST(UriValueTest, ParsesFiniteNumbers) {
  StatusOr<UriLocation> uri =
      ParseUriLocation("folder", "/d?a=5&b=-0.05&c=2.5e3&d=+1.5&e=fast&f=&g=inf&h=nan&i= 1&j=1,5&k=1e999&l=0x1p3&m=+-1");
  ASSERT_TRUE(uri.ok()) << uri.status().ToString();
  auto param = [&](const char* key) { return UriParam{key, *uri->Find(key)}; };
  EXPECT_EQ(*ParseUriDouble(*uri, param("a")), 5.0);
  EXPECT_EQ(*ParseUriDouble(*uri, param("b")), -0.05);
  EXPECT_EQ(*ParseUriDouble(*uri, param("c")), 2500.0);
  EXPECT_EQ(*ParseUriDouble(*uri, param("d")), 1.5);
  for (const char* bad : {"e", "f", "g", "h", "i", "j", "k", "l", "m"}) {
    StatusOr<double> value = ParseUriDouble(*uri, param(bad));
    ASSERT_FALSE(value.ok()) << bad;
    EXPECT_EQ(value.status().code(), StatusCode::kInvalidArgument);
    EXPECT_EQ(value.status().message(),
              std::string(bad) + "=" + *uri->Find(bad) + " in '" + uri->uri() + "' is not a number");
  }
}

}  // namespace
}  // namespace viewsphere
