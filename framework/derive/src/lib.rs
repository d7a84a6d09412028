//! supple's derives. [`macro@params`]: a plugin's parameters written once, as the struct
//! its RON `params: ( ... )` parse into; the serde defaults and the list that validation
//! messages and `supple plugins` show (name, type, default, doc) are made from it.
//!
//! Use it through `supple_plugin_api::params`, which re-exports it.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

use proc_macro::TokenStream;
use proc_macro2::{Span, TokenStream as Tokens};
use quote::{format_ident, quote};
use syn::spanned::Spanned;
use syn::{Attribute, Expr, Fields, ItemStruct, Lit, LitStr, Type};

/// Declares a plugin's parameter struct, each parameter once.
///
/// It derives serde's `Deserialize` for the struct, refusing unknown fields (through
/// `supple_plugin_api::serde`, so a plugin needs no serde dependency); a struct that wants
/// its own derive writes `#[derive(serde::Deserialize)]` below this attribute. Every field needs a doc
/// comment (what it means, with its unit): it becomes the parameter's doc. A field without
/// `#[param(default ...)]` is required. Field attributes:
///
/// - `#[param(default = EXPR)]`: the default, any expression of the field's type (a string
///   literal for a `String`). The list shows the value's `Debug`, which is RON for
///   numbers, strings, `bool`, `Option`, lists, tuples and unit or tuple variants.
/// - `#[param(default)]`: the type's `Default`.
/// - `text = "..."`: the default's RON text, where its `Debug` is not RON (a struct).
/// - `ty = "..."`: the type as a user reads it (`"Latest | Mean"`), where the Rust type
///   says too little; any expression that gives a `&str` (a `String` made at run time).
///
/// It implements `supple_plugin_api::DeclaredParams` (`specs()`, the list) and adds a unit
/// test to the crate that parses each listed default text and compares it with the serde
/// default, so a list that drifts from the struct fails.
#[proc_macro_attribute]
pub fn params(attr: TokenStream, item: TokenStream) -> TokenStream {
    if !attr.is_empty() {
        return syn::Error::new(Span::call_site(), "#[params] takes no arguments").to_compile_error().into();
    }
    let item = syn::parse_macro_input!(item as ItemStruct);
    match expand(item) {
        Ok(t) => t.into(),
        Err(e) => e.to_compile_error().into(),
    }
}

/// One field's declaration.
struct Field {
    ident: syn::Ident,
    ty: Type,
    /// The name a pipeline writes: the field's, or its `#[serde(rename)]`.
    name: String,
    doc: String,
    /// The type as a user reads it (an expression that gives a `&str`).
    ty_text: Tokens,
    /// The default's value, and its RON text where given (else the value's `Debug`);
    /// none: required.
    default: Option<(Tokens, Option<String>)>,
    /// The field's serde attributes (without defaults), for the test's one-field struct.
    serde_attrs: Vec<Attribute>,
}

fn expand(mut item: ItemStruct) -> syn::Result<Tokens> {
    let name = item.ident.clone();
    if !item.generics.params.is_empty() {
        return Err(syn::Error::new(item.generics.span(), "#[params]: a parameter struct has no generics"));
    }
    if !matches!(item.fields, Fields::Named(_)) {
        return Err(syn::Error::new(item.span(), "#[params]: expected a struct with named fields"));
    }
    let mut fields = Vec::new();
    add_deserialize(&mut item.attrs);
    let Fields::Named(named) = &mut item.fields else { unreachable!("checked above") };
    for f in named.named.iter_mut() {
        let field = read_field(f)?;
        if field.default.is_some() {
            let fn_name = default_fn(&name, &field.ident).to_string();
            f.attrs.push(syn::parse_quote!(#[serde(default = #fn_name)]));
        }
        fields.push(field);
    }
    let default_fns = fields.iter().filter_map(|f| {
        let (value, _) = f.default.as_ref()?;
        let (ty, fname) = (&f.ty, default_fn(&name, &f.ident));
        Some(quote! {
            #[doc(hidden)]
            #[allow(non_snake_case)]
            fn #fname() -> #ty { #value }
        })
    });
    let specs = fields.iter().map(|f| {
        let (n, ty, doc) = (&f.name, &f.ty_text, &f.doc);
        let ty = quote!(::std::convert::AsRef::<str>::as_ref(&#ty));
        match &f.default {
            Some((_, text)) => {
                let text = default_text(&name, &f.ident, text);
                quote!(::supple_plugin_api::ParamSpec::optional(#n, #ty, &#text, #doc))
            }
            None => quote!(::supple_plugin_api::ParamSpec::required(#n, #ty, #doc)),
        }
    });
    let checks = fields.iter().filter_map(|f| {
        let (_, text) = f.default.as_ref()?;
        let (ident, ty, attrs, fname) = (&f.ident, &f.ty, &f.serde_attrs, default_fn(&name, &f.ident));
        let n = &f.name;
        let text = default_text(&name, &f.ident, text);
        Some(quote! {{
            #[derive(::supple_plugin_api::serde::Deserialize)]
            #[serde(crate = "::supple_plugin_api::serde")]
            struct One { #(#attrs)* #ident: #ty }
            let text: ::std::string::String = #text;
            let one: One = ::supple_plugin_api::Params::from_ron(::std::format!("({}: {})", #n, text))
                .parse()
                .map_err(|e| ::std::format!("{}: the listed default {} does not parse (give `text`): {}", #n, text, e))?;
            let (listed, serde) = (::std::format!("{:?}", one.#ident), ::std::format!("{:?}", #fname()));
            if listed != serde {
                return ::std::result::Result::Err(::std::format!(
                    "{}: the listed default {} reads as {} but the serde default is {}", #n, text, listed, serde
                ));
            }
        }})
    });
    let test = format_ident!("{}_listed_defaults_are_the_serde_defaults", name);
    Ok(quote! {
        #item
        #(#default_fns)*
        impl ::supple_plugin_api::DeclaredParams for #name {
            fn specs() -> ::std::vec::Vec<::supple_plugin_api::ParamSpec> {
                ::std::vec![#(#specs),*]
            }
            fn defaults_agree() -> ::std::result::Result<(), ::std::string::String> {
                #(#checks)*
                ::std::result::Result::Ok(())
            }
        }
        #[cfg(test)]
        #[test]
        #[allow(non_snake_case)]
        fn #test() {
            if let ::std::result::Result::Err(e) = <#name as ::supple_plugin_api::DeclaredParams>::defaults_agree() {
                ::std::panic!("{}: {}", ::std::stringify!(#name), e);
            }
        }
    })
}

/// Derives `Deserialize` through `supple_plugin_api::serde` (so a plugin needs no serde of
/// its own), refusing unknown fields (a misspelt parameter is an error, not a default),
/// unless the struct derives it itself.
fn add_deserialize(attrs: &mut Vec<Attribute>) {
    let derives_it = attrs.iter().filter(|a| a.path().is_ident("derive")).any(|a| {
        let mut found = false;
        let _ = a.parse_nested_meta(|m| {
            found |= m.path.segments.last().is_some_and(|s| s.ident == "Deserialize");
            Ok(())
        });
        found
    });
    if !derives_it {
        attrs.push(syn::parse_quote!(#[derive(::supple_plugin_api::serde::Deserialize)]));
        attrs.push(syn::parse_quote!(#[serde(crate = "::supple_plugin_api::serde", deny_unknown_fields)]));
    }
}

fn default_fn(s: &syn::Ident, f: &syn::Ident) -> syn::Ident {
    format_ident!("__supple_default_{}_{}", s, f)
}

/// The listed default's RON text, a `String`: the one given, else the serde default's
/// `Debug` (which is RON for numbers, strings, `bool`, `Option`, lists, tuples and unit or
/// tuple variants; the unit test refuses any other).
fn default_text(s: &syn::Ident, f: &syn::Ident, text: &Option<String>) -> Tokens {
    let fname = default_fn(s, f);
    match text {
        Some(t) => quote!(::std::string::String::from(#t)),
        None => quote!(::std::format!("{:?}", #fname())),
    }
}

/// Reads a field's doc and `#[param(...)]`, removing the latter from the field.
fn read_field(f: &mut syn::Field) -> syn::Result<Field> {
    let ident = f.ident.clone().expect("named fields");
    let mut doc = Vec::new();
    let (mut default, mut default_expr, mut text, mut ty_text) = (false, None::<Expr>, None::<LitStr>, None::<Expr>);
    let mut name = ident.to_string();
    let mut serde_attrs = Vec::new();
    for a in &f.attrs {
        if a.path().is_ident("doc") {
            if let syn::Meta::NameValue(nv) = &a.meta {
                if let Expr::Lit(syn::ExprLit { lit: Lit::Str(s), .. }) = &nv.value {
                    doc.push(s.value().trim().to_string());
                }
            }
        } else if a.path().is_ident("serde") {
            let mut has_default = false;
            let _ = a.parse_nested_meta(|m| {
                has_default |= m.path.is_ident("default");
                if m.input.peek(syn::Token![=]) {
                    let v: Expr = m.value()?.parse()?;
                    if let (true, Expr::Lit(syn::ExprLit { lit: Lit::Str(s), .. })) = (m.path.is_ident("rename"), &v) {
                        name = s.value();
                    }
                }
                Ok(())
            });
            if has_default {
                return Err(syn::Error::new(a.span(), "#[params]: write the default as #[param(default = ...)], not #[serde(default)]"));
            }
            serde_attrs.push(a.clone());
        } else if a.path().is_ident("param") {
            a.parse_nested_meta(|m| {
                if m.path.is_ident("default") {
                    default = true;
                    if m.input.peek(syn::Token![=]) {
                        default_expr = Some(m.value()?.parse()?);
                    }
                } else if m.path.is_ident("text") {
                    text = Some(m.value()?.parse()?);
                } else if m.path.is_ident("ty") {
                    ty_text = Some(m.value()?.parse()?);
                } else {
                    return Err(m.error("#[param]: expected default, default = ..., text = \"...\" or ty = \"...\""));
                }
                Ok(())
            })?;
        }
    }
    f.attrs.retain(|a| !a.path().is_ident("param"));
    let doc = doc.join(" ").trim().to_string();
    if doc.is_empty() {
        return Err(syn::Error::new(ident.span(), format!("#[params]: `{ident}` needs a doc comment: what it means, with its unit")));
    }
    let ty = f.ty.clone();
    if text.is_some() && !default {
        return Err(syn::Error::new(ident.span(), "#[param]: `text` goes with `default`"));
    }
    let text = text.map(|t| t.value());
    let default = match (default, default_expr) {
        (false, _) => None,
        // a string literal for a String (or any type made from one)
        (true, Some(e @ Expr::Lit(syn::ExprLit { lit: Lit::Str(_), .. }))) => Some((quote!(::std::convert::Into::into(#e)), text)),
        (true, Some(e)) => Some((quote!(#e), text)),
        (true, None) => Some((quote!(<#ty as ::std::default::Default>::default()), text)),
    };
    let ty_text = match ty_text {
        Some(e) => quote!(#e),
        None => {
            let t = type_text(&ty);
            quote!(#t)
        }
    };
    Ok(Field { ident, name, ty, doc, ty_text, default, serde_attrs })
}

/// The Rust type as a user reads it: `Option<[f64; 3]>`, without the tokens' spaces.
fn type_text(ty: &Type) -> String {
    let mut s = quote!(#ty).to_string();
    for (from, to) in [
        (" < ", "<"),
        ("< ", "<"),
        (" <", "<"),
        (" >", ">"),
        (" ,", ","),
        (" ;", ";"),
        ("[ ", "["),
        (" ]", "]"),
        (" :: ", "::"),
        ("( ", "("),
        (" )", ")"),
    ] {
        s = s.replace(from, to);
    }
    s
}
